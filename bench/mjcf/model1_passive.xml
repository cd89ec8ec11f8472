<!-- Model 1 of smic (docs/method.md §2.1-2.3) as a general-engine reference: PASSIVE mechanism only.

     vehicle m_v (slide x) -> platform m_b (slide y, spring k from its free length, damper c)
     -> link 1 (hinge z at the platform point, COM at L1/2, I1 about the COM)
     -> link 2 (hinge z at L1 along link 1, angle relative to link 1, COM at L2/2, I2).
     Planar in x-y, gravity along -y.  No controller, no contact (MuJoCo's mj_step with RK4 on
     the same equations of motion as smic's plant with zero torque).  The numbers are the
     model-1 defaults of the manifest (m_v=5, m_b=2.5, m1=m2=1, L1=L2=0.5, I1=I2=0.125, k=2000,
     c=100, g=9.81); bench/python/smic_bench/mujoco_peer.py checks them against the manifest.
     qpos order (the tree): [x, y, theta1, theta2]; smic's order is [y, x, theta1, theta2]. -->
<mujoco model="smic_model1_passive">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0002" integrator="RK4" gravity="0 -9.81 0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="vehicle" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <!-- rotational inertia of the point masses is irrelevant (no rotational DOF above them) -->
      <inertial pos="0 0 0" mass="5" diaginertia="1e-3 1e-3 1e-3"/>
      <body name="platform" pos="0 0 0">
        <joint name="y" type="slide" axis="0 1 0" stiffness="2000" damping="100" springref="0"/>
        <inertial pos="0 0 0" mass="2.5" diaginertia="1e-3 1e-3 1e-3"/>
        <body name="link1" pos="0 0 0">
          <joint name="theta1" type="hinge" axis="0 0 1"/>
          <!-- only the z inertia matters (hinges about z) -->
          <inertial pos="0.25 0 0" mass="1" diaginertia="0.1 0.1 0.125"/>
          <body name="link2" pos="0.5 0 0">
            <joint name="theta2" type="hinge" axis="0 0 1"/>
            <inertial pos="0.25 0 0" mass="1" diaginertia="0.1 0.1 0.125"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
