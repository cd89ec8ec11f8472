"""The seed paper's scenarios (docs/method.md §2.5–§2.6, §3.8) as config documents.

Each builder returns the nested dict of a :class:`~smic.config.Config`; :data:`SCENARIOS`
names them with their acceptance tables (``tables/*.toml``) and figure sets, and is
registered with the library under the entry-point group ``smic.scenarios``.
"""

from __future__ import annotations

import math

from ..exceptions import ConfigError
from ..scenarios import Scenario
from .criteria import criteria_rows

#: the gain sets of §2.6
GAIN_SETS = ("default", "paper_strict")


def model1_gains(gains: str = "default", K_w: float = 1000.0) -> dict:
    """Default SMIC gains of Model 1 (docs/method.md §2.6) as a controller section.

    Contact-phase impedance omega_c ~ 11 rad/s with damping ratio 0.9, sliding bandwidth
    omega_s = 20 rad/s (40 and no contact-force compensation for ``"paper_strict"``).
    """
    if gains not in GAIN_SETS:
        raise ConfigError(f"gains = {gains!r}: must be one of {', '.join(GAIN_SETS)}")
    K_m = [100.0, 100.0, 100.0]
    K_f = [0.02, 0.02, 0.0]
    zeta_c = 0.9
    B_m = [2.0 * zeta_c * math.sqrt(km + kf * K_w) for km, kf in zip(K_m, K_f)]
    omega_s = 20.0 if gains == "default" else 40.0
    zeta_s, phi = 1.0, 0.05
    return {
        "law": "smic",
        "fast": "none",  # K_p = 0 at the nominal stiffness [D-4]
        "K_p": 0.0,
        "contact_force_compensation": gains == "default",
        "slow_configuration": "measured",
        "M_m": 1.0,
        "B_m": B_m,
        "K_m": K_m,
        "K_f": K_f,
        "F1": 5.0,
        "F2": 1.0,
        "A": -1.0,
        "k_s": 2.0 * zeta_s * omega_s * phi,
        "beta": omega_s**2,
        "phi": phi,
        "k_m": 1e-4,
        "K_N": 0.0,
    }


def _model1_common(gains: str) -> dict:
    return {
        "model": "model1",
        "controller": model1_gains(gains),
        "sim": {
            "dt": 2e-4,
            "t_final": 8.0,
            "integrator": "rk4",
            "record_every": 5,
            # static equilibrium, cruising at 0.1 m/s
            "q0": [0.0, 0.0, math.radians(60.0), math.radians(30.0)],
            "qd0": [0.0, 0.1, 0.0, 0.0],
            "start": "equilibrium",
        },
    }


def model1_wall(gains: str = "default") -> dict:
    """Model 1, case 1: vertical wall, contact along +x [A-1.6]."""
    F_d, K_w, x_d = 2.25, 1000.0, 0.7
    d = _model1_common(gains)
    d["name"] = "model1-wall"
    d["task"] = {
        "reference": [
            # x_e: base speed + 0.01 m/s approach, 0.2 s stop blend ending at x_d
            {"velocity": 0.11, "stop_at": x_d, "stop_duration": 0.2},
            {"velocity": 0.0},  # y_e held at its initial value
            {"velocity": 0.1},  # x_b = 0.1 t
        ],
        "F_d": [F_d, 0.0, 0.0],
    }
    d["environment"] = {
        # the impedance equilibrium e = 0, F = F_d needs x_w = x_d - F_d / K_w
        "surface": {"normal": [1.0, 0.0], "offset": x_d - F_d / K_w, "origin": "absolute",
                    "stiffness": K_w, "damping": 0.0},
        "road": {"kind": "none"},
    }
    return d


def model1_roof(gains: str = "default") -> dict:
    """Model 1, case 2: horizontal roof 10 mm above the initial end effector [A-1.7]."""
    F_d, K_w = 2.25, 1000.0
    d = _model1_common(gains)
    d["name"] = "model1-roof"
    d["task"] = {
        "reference": [
            {"velocity": 0.1},  # x_e moves with the base
            # y_e: rise at 0.01 m/s from 3 s, stop blend ending at y_w + F_d / K_w
            {"velocity": 0.0, "blends": [[3.0, 0.01, 0.2]], "stop_offset": 0.010 + F_d / K_w,
             "stop_duration": 0.2},
            {"velocity": 0.1},
        ],
        "F_d": [0.0, F_d, 0.0],
    }
    d["environment"] = {
        "surface": {"normal": [0.0, 1.0], "offset": 0.010, "origin": "initial",
                    "stiffness": K_w, "damping": 0.0},
        "road": {"kind": "none"},
    }
    return d


def model2_gains(gains: str = "default", K_w: float = 1000.0) -> dict:
    """Default SMIC gains of Model 2 (docs/method.md §3.9): omega_m = 3 rad/s, omega_s = 3 rad/s."""
    if gains not in GAIN_SETS:
        raise ConfigError(f"gains = {gains!r}: must be one of {', '.join(GAIN_SETS)}")
    K_m = [9.0] * 5
    K_f = [0.0, 0.0, 0.0, 0.01, 0.0]
    B_m = [2.0 * 1.0 * math.sqrt(km + kf * K_w) for km, kf in zip(K_m, K_f)]
    omega_s, zeta_s, phi = 3.0, 1.0, 0.05
    return {
        "law": "smic", "fast": "none", "K_p": 0.0,
        "contact_force_compensation": gains == "default",
        "slow_configuration": "measured",
        "M_m": 1.0, "B_m": B_m, "K_m": K_m, "K_f": K_f,
        "F1": 3.0, "F2": 1.0, "A": -1.0,
        "k_s": 2.0 * zeta_s * omega_s * phi, "beta": omega_s**2, "phi": phi,
        "k_m": 1e-4, "K_N": 3.0,
    }


def model2_wall(gains: str = "default", paper_literal: bool = False) -> dict:
    """Model 2: approach and press a wall normal to y (docs/method.md §3.8) [A-2.6].

    ``paper_literal``: the paper's suspension values as per-corner springs (s_K = 1, §3.6).
    """
    F_dy, K_w, y_d = 2.5, 1000.0, 4.5
    return {
        "model": "model2",
        "name": "model2-wall" + ("-paper-literal" if paper_literal else ""),
        "plant": {"s_K": 1.0} if paper_literal else {},
        "controller": model2_gains(gains, K_w),
        "task": {
            "reference": [
                # heading psi_b + theta1: quintic 60 -> 85 deg over 2 s
                {"moves": [[0.0, math.radians(85.0), 2.0]], "moves_absolute": True},
                {"velocity": 0.0},  # end-effector pitch theta2 + theta3 + theta4 held at 0
                {"velocity": 0.1},  # x_e = x_e0 + 0.1 t
                # y_e: rest-to-rest quintic to y_d = 4.5 m over 3 s
                {"moves": [[0.0, y_d, 3.0]], "moves_absolute": True},
                {"velocity": -0.25},  # z_e = z_e0 - 0.25 t
            ],
            "F_d": [0.0, 0.0, 0.0, F_dy, 0.0],
        },
        "environment": {
            "surface": {"normal": [0.0, 1.0, 0.0], "offset": y_d - F_dy / K_w,
                        "origin": "absolute", "stiffness": K_w, "damping": 0.0},
            "road": {"kind": "none"},
        },
        "sim": {
            "dt": 2e-4, "t_final": 10.0, "integrator": "rk4", "record_every": 10,
            # fast coordinates at the static equilibrium of the initial pose
            "q0": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 3, math.pi / 9, math.pi / 9,
                   -2 * math.pi / 9],
            "qd0": [0.0] * 9,
            "start": "equilibrium",
        },
    }


def _with_tables(d: dict, table: str, figures: str, kind: str | None = None) -> dict:
    """The scenario document with its acceptance table and figure set."""
    d["criteria"] = criteria_rows(table, kind)
    d["figures"] = figures
    return d


#: the seed paper's scenarios (registered under the entry-point group ``smic.scenarios``)
SCENARIOS = (
    Scenario("model1-wall", "model 1, case 1: slide the end effector along x into a vertical "
             "wall and press with F_d = 2.25 N (Figs. 3-11)",
             lambda gains: _with_tables(model1_wall(gains), "model1_wall", "paper.model1"),
             GAIN_SETS),
    Scenario("model1-roof", "model 1, case 2: press up against a horizontal roof 10 mm above "
             "the end effector with F_d = 2.25 N while the vehicle drives (Figs. 12-17)",
             lambda gains: _with_tables(model1_roof(gains), "model1_roof", "paper.model1"),
             GAIN_SETS),
    Scenario("model2-wall", "model 2: drive the differential-drive base towards a wall and "
             "press the 4-DOF arm's tool on it with 2.5 N (Figs. 19-22 analogues)",
             lambda gains: _with_tables(model2_wall(gains), "model2_wall", "paper.model2"),
             GAIN_SETS),
    Scenario("model2-wall-paper-literal", "model 2 with the paper's suspension values taken "
             "literally (s_K = 1): runs and fails as docs/method.md §3.6 explains; every "
             "criterion is reported, none gates",
             lambda gains: _with_tables(model2_wall(gains, paper_literal=True), "model2_wall",
                                        "paper.model2", kind="SOFT"),
             GAIN_SETS),
)
