"""Model 1: planar 2-link arm on a vehicle with a flexible vertical platform (docs/method.md §2).

Coordinates ``X = [y, x, theta1, theta2]``: ``y`` is the platform's vertical position measured
from the spring's free length (flexible, fast), ``x`` the vehicle/platform horizontal position,
``theta1`` the angle of link 1 from +x and ``theta2`` the angle of link 2 relative to link 1
[A-1.2].  Link centres of mass at mid-link and inertias about the COM [A-1.3]; the platform is a
point mass riding on the vehicle [A-1.4]; joint 1 sits on the platform's reference point [A-1.1].

As a kinematic tree (x up, the plane is x-y, gravity along -y): world -PX(x)-> vehicle m_v
-PY(y)-> platform m_b -RZ(theta1)-> link 1 -RZ(theta2) at (L1, 0, 0)-> link 2.
"""

from __future__ import annotations

from ..spec import (BodySpec, EndEffectorSpec, FlexibleSpec, JointSpec, ModelSpec, Parameter,
                    SpringSpec, TaskRowSpec)

SPEC = ModelSpec(
    name="model1",
    doc="2-DOF planar arm on a 1-DOF moving base, flexible vertical coupling (docs/method.md §2)",
    parameters=(
        Parameter("m_v", 5.0, "kg", "vehicle mass (moves in x only)", 0.0, True),
        Parameter("m_b", 2.5, "kg", "base platform mass (moves in x and y)", 0.0, True),
        Parameter("m1", 1.0, "kg", "link 1 mass", 0.0, True),
        Parameter("m2", 1.0, "kg", "link 2 mass", 0.0, True),
        Parameter("L1", 0.5, "m", "link 1 length (COM at L1/2)", 0.0, True),
        Parameter("L2", 0.5, "m", "link 2 length (COM at L2/2)", 0.0, True),
        Parameter("I1", 0.125, "kg*m^2", "link 1 inertia about its COM", 0.0, True),
        Parameter("I2", 0.125, "kg*m^2", "link 2 inertia about its COM", 0.0, True),
        Parameter("k", 2000.0, "N/m", "base spring stiffness", 0.0, True),
        Parameter("c", 100.0, "N*s/m", "base damper", 0.0, False),
        Parameter("g", 9.81, "m/s^2", "gravitational acceleration (along -y)", 0.0, False),
    ),
    gravity=(0, "-g", 0),
    # world -PX(x)-> vehicle -PY(y)-> platform -RZ(theta1)-> link 1 -RZ(theta2)-> link 2
    joints=(
        JointSpec("x", "prismatic", "x", doc="vehicle and platform horizontal position"),
        JointSpec("y", "prismatic", "y", parent="x",
                  doc="platform vertical position from the spring free length"),
        JointSpec("theta1", "revolute", "z", parent="y",
                  doc="link 1 angle from +x, counter-clockwise"),  # on the platform
        JointSpec("theta2", "revolute", "z", parent="theta1", origin=("L1", 0, 0),
                  doc="link 2 angle relative to link 1"),
    ),
    bodies=(
        BodySpec("x", "m_v", name="vehicle"),
        BodySpec("y", "m_b", name="platform"),  # a point mass riding on the vehicle
        # COMs at mid-link, inertias about the COM
        BodySpec("theta1", "m1", com=("L1/2", 0, 0), inertia=(0, 0, "I1"), name="link1"),
        BodySpec("theta2", "m2", com=("L2/2", 0, 0), inertia=(0, 0, "I2"), name="link2"),
    ),
    flexible=FlexibleSpec(coordinates=("y",),
                          springs=(SpringSpec("y", stiffness=("k",), damping="c"),)),
    end_effector=EndEffectorSpec("theta2", point=("L2", 0, 0), axes=("x", "y")),
    # [D-2]: the end effector augmented with the base position; task force F = [F_x, F_y, 0]
    task=(
        TaskRowSpec("x_e", "ee.x", "m"),
        TaskRowSpec("y_e", "ee.y", "m"),
        TaskRowSpec("x_b", "x", "m"),
    ),
    emit_coriolis_matrix=True,
)


def Model1():
    """The model-1 description (a :class:`~smic_codegen.spec_model.SpecDescription`)."""
    from ..spec_model import SpecDescription

    return SpecDescription(SPEC)
