"""Model 2: 10-DOF FBMM — differential-drive base on a suspension + 4-DOF arm (docs/method.md §3).

Coordinates (docs/method.md §3.3) ``q = [z_b, theta_b, phi_b | x_b, y_b, psi_b, theta_l, theta_r,
theta1..theta4]``; the fast coordinates are the suspension heave, pitch and roll.  The state
velocities are the quasi-velocities ``v = [z_b', theta_b', phi_b', theta_l', theta_r',
theta1'..theta4']`` with ``q' = S(q) v`` (rolling without slip and no lateral slip of the rear
wheels); ``x_b, y_b, psi_b`` are integrated from that kinematic constraint.

Kinematic tree [A-2.1]: world -PX(x_b)-> -PY(y_b)-> -RZ(psi_b)-> axle frame A (rear-axle
midpoint on the ground); A carries the two rear wheels (RY, massless, spin inertia I_w
[A-2.2]) and, at (a, 0, h_s), -PZ(z_b)-> -RY(theta_b)-> -RX(phi_b)-> the plate B
(R_B = R_z(psi) R_y(theta_b) R_x(phi_b), COM at its centre).  On B at its centre: -RZ(theta1)->
vertical column (link 1) -RY(-theta2) at (0, 0, L1)-> link 2 -RY(-theta3)-> link 3
-RY(-theta4)-> link 4; links 2-4 lie along their local x (theta_i > 0 raises the link).

Suspension [A-2.5]: four vertical corner units at (+-a, +-b, 0) in B with deflection
``delta_i = z_b - s_x a sin(theta_b) + s_y b sin(phi_b) cos(theta_b)``, compression
``c_i = -delta_i``, force ``s_K (K2 + K1 c_i) c_i`` (potential ``s_K (K2 c^2/2 + K1 c^3/3)``),
dampers ``c_d`` per corner on ``delta_i'``; stiffness scale s_K = 10 by default [D-5].
"""

from __future__ import annotations

import math

from ..spec import (BodySpec, DiffDriveBase, EndEffectorSpec, FlexibleSpec, JointSpec, ModelSpec,
                    Parameter, SuspensionSpec, TaskRowSpec)

CORNERS = ((1, 1), (1, -1), (-1, 1), (-1, -1))  # (s_x, s_y): FL, FR, RL, RR


def _corner(sx, sy):
    return ("a" if sx > 0 else "-a", "b" if sy > 0 else "-b")


SPEC = ModelSpec(
    name="model2",
    doc=("10-DOF FBMM: nonholonomic differential-drive base on a nonlinear suspension "
         "(heave, pitch, roll) + 4-DOF arm (docs/method.md §3)"),
    parameters=(
        Parameter("m_b", 20.0, "kg", "plate (sprung) mass", 0.0, True),
        Parameter("a", 1.0, "m", "plate half length", 0.0, True),
        Parameter("b", 0.5, "m", "plate half width", 0.0, True),
        Parameter("I_bx", 1.67, "kg*m^2", "plate roll inertia", 0.0, True),
        Parameter("I_by", 6.67, "kg*m^2", "plate pitch inertia", 0.0, True),
        Parameter("I_bz", 8.3, "kg*m^2", "plate yaw inertia", 0.0, True),
        Parameter("m1", 5.0, "kg", "link 1 mass", 0.0, True),
        Parameter("m2", 5.0, "kg", "link 2 mass", 0.0, True),
        Parameter("m3", 3.0, "kg", "link 3 mass", 0.0, True),
        Parameter("m4", 2.0, "kg", "link 4 mass", 0.0, True),
        Parameter("L1", 2.0, "m", "link 1 (column) length", 0.0, True),
        Parameter("L2", 2.0, "m", "link 2 length", 0.0, True),
        Parameter("L3", 1.5, "m", "link 3 length", 0.0, True),
        Parameter("L4", 1.0, "m", "link 4 length", 0.0, True),
        Parameter("I_L1", 1.67, "kg*m^2", "link 1 transverse inertia", 0.0, True),
        Parameter("I_L2", 1.67, "kg*m^2", "link 2 transverse inertia", 0.0, True),
        Parameter("I_L3", 0.56, "kg*m^2", "link 3 transverse inertia", 0.0, True),
        Parameter("I_L4", 0.17, "kg*m^2", "link 4 transverse inertia", 0.0, True),
        Parameter("I_ax", 0.01, "kg*m^2", "link axial inertia [A-2.3]", 0.0, True),
        Parameter("r_w", 0.2, "m", "rear wheel radius [A-2.2]", 0.0, True),
        Parameter("b_w", 0.5, "m", "rear half track [A-2.2]", 0.0, True),
        Parameter("I_w", 0.04, "kg*m^2", "wheel spin inertia [A-2.2]", 0.0, False),
        Parameter("h_s", 0.4, "m", "plate COM height at free spring length [A-2.3]", 0.0, False),
        Parameter("K1", 1000.0, "N/m^2", "suspension hardening coefficient (33)", 0.0, False),
        Parameter("K2", 1000.0, "N/m", "suspension linear stiffness (33)", 0.0, True),
        Parameter("s_K", 10.0, "1", "suspension stiffness scale [D-5]", 0.0, True),
        Parameter("c_d", 100.0, "N*s/m", "damper per corner [A-2.5]", 0.0, False),
        Parameter("g", 9.81, "m/s^2", "gravitational acceleration (along -z)", 0.0, False),
    ),
    gravity=(0, 0, "-g"),
    # world -PX(x_b)-> -PY(y_b)-> -RZ(psi_b)-> axle frame A; wheels RY at (0, +-b_w, r_w) on A,
    # massless with spin inertia I_w
    base=DiffDriveBase(
        x="x_b", y="y_b", heading="psi_b", left_wheel="theta_l", right_wheel="theta_r",
        wheel_radius="r_w", half_track="b_w", wheel_inertia="I_w",
        x_doc="rear-axle midpoint, world x", y_doc="rear-axle midpoint, world y",
        heading_doc="heading (yaw)", left_wheel_doc="left rear wheel angle",
        right_wheel_doc="right rear wheel angle"),
    joints=(
        # plate B at (a, 0, h_s) on A: heave, pitch, roll
        JointSpec("z_b", "prismatic", "z", parent="psi_b", origin=("a", 0, "h_s"),
                  doc="suspension heave of the plate (up)"),
        JointSpec("theta_b", "revolute", "y", parent="z_b",
                  doc="plate pitch (> 0 lowers the nose)"),
        JointSpec("phi_b", "revolute", "x", parent="theta_b",
                  doc="plate roll (> 0 lowers the right side)"),
        # the arm: a yaw turntable (column) and three pitch joints (theta_i > 0 raises link i)
        JointSpec("theta1", "revolute", "z", parent="phi_b", doc="arm yaw turntable"),
        JointSpec("theta2", "revolute", "-y", parent="theta1", origin=(0, 0, "L1"),
                  doc="arm pitch joint 2 (shoulder)"),
        JointSpec("theta3", "revolute", "-y", parent="theta2", origin=("L2", 0, 0),
                  doc="arm pitch joint 3 (elbow)"),
        JointSpec("theta4", "revolute", "-y", parent="theta3", origin=("L3", 0, 0),
                  doc="arm pitch joint 4 (wrist)"),
    ),
    bodies=(
        BodySpec("phi_b", "m_b", inertia=("I_bx", "I_by", "I_bz"), name="plate"),
        BodySpec("theta1", "m1", com=(0, 0, "L1/2"), inertia=("I_L1", "I_L1", "I_ax"),
                 name="link1"),
        BodySpec("theta2", "m2", com=("L2/2", 0, 0), inertia=("I_ax", "I_L2", "I_L2"),
                 name="link2"),
        BodySpec("theta3", "m3", com=("L3/2", 0, 0), inertia=("I_ax", "I_L3", "I_L3"),
                 name="link3"),
        BodySpec("theta4", "m4", com=("L4/2", 0, 0), inertia=("I_ax", "I_L4", "I_L4"),
                 name="link4"),
    ),
    # four corner units at (+-a, +-b) in B, s_K (K2 + K1 c) c, stiffness scale [D-5]
    flexible=FlexibleSpec(
        coordinates=("z_b", "theta_b", "phi_b"),
        suspension=SuspensionSpec(heave="z_b", pitch="theta_b", roll="phi_b",
                                  corners=tuple(_corner(sx, sy) for sx, sy in CORNERS),
                                  stiffness=("K2", "K1"), scale="s_K", damping="c_d")),
    end_effector=EndEffectorSpec("theta4", point=("L4", 0, 0), axes=("x", "y", "z")),
    # (34): [psi_b + theta1, theta2 + theta3 + theta4, p_e]
    task=(
        TaskRowSpec("heading", "psi_b + theta1", "rad", angle=True),
        TaskRowSpec("pitch", "theta2 + theta3 + theta4", "rad", angle=True),
        TaskRowSpec("x_e", "ee.x", "m"),
        TaskRowSpec("y_e", "ee.y", "m"),
        TaskRowSpec("z_e", "ee.z", "m"),
    ),
    emit_coriolis_matrix=False,  # 12x12 Christoffel symbols are not worth their code size
)


def Model2():
    """The model-2 description (a :class:`~smic_codegen.spec_model.SpecDescription`)."""
    from ..spec_model import SpecDescription

    return SpecDescription(SPEC)


def corner_deflections(dy, P):
    """Corner deflections delta_i (up positive) for FL, FR, RL, RR, SX (4,).

    Parameters
    ----------
    dy : SX (3,)
        Suspension deflection (z_b, theta_b, phi_b) - u_r [m, rad, rad].
    P : dict
        Parameter symbols by name (``a``, ``b`` used).
    """
    return Model2().corner_deflections(dy, P)


Model2.corner_deflections = corner_deflections  # the name the hand-written class had

#: initial slow coordinates of the paper's scenario [A-2.4] (x_b, y_b, psi_b, wheels, arm)
INITIAL_SLOW = (0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 3, math.pi / 9, math.pi / 9, -2 * math.pi / 9)
