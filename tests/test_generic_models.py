"""Properties every model must have, checked on every registered model — the built-ins and the
user models compiled at run time by ``tests/conftest.py`` (docs/method.md V-1, V-2, V-4).

Nothing here knows a model: states are drawn from the manifest's coordinate units, dampers are
found by their units, the passive run uses the default config of the model.
"""

from __future__ import annotations

import numpy as np
import pytest

import smic


def _state(model, rng, scale=1.0):
    """Random coordinates: deflections of +-1 cm / +-0.02 rad on the flexible ones, angles in
    (-pi, pi), positions within +-1 m; velocities within +-1."""
    q = np.empty(model.nq)
    for i, u in enumerate(model.coordinate_units):
        if i < model.ny:
            q[i] = rng.uniform(-0.01, 0.01) if u == "m" else rng.uniform(-0.02, 0.02)
        else:
            q[i] = rng.uniform(-np.pi, np.pi) if u == "rad" else rng.uniform(-1, 1)
    v = rng.uniform(-1, 1, model.nv) * scale
    v[:model.ny] *= 0.1
    return q, v


def _params(model, rng):
    return {k: v * rng.uniform(0.7, 1.3) for k, v in model.parameters.items()}


def _qdot(model, q, v, P):
    return model.velocity_map(q, P) @ v


def test_v1_reduced_mass_matrix_is_spd(any_model, rng):
    for _ in range(200):
        q, _ = _state(any_model, rng)
        Mv = any_model.reduced_mass_matrix(q, _params(any_model, rng))
        assert np.max(np.abs(Mv - Mv.T)) <= 1e-12 * max(1.0, np.max(np.abs(Mv)))
        assert np.linalg.eigvalsh(Mv).min() > 0


def test_v2_power_balance_of_the_inertial_terms(any_model, rng):
    """``v^T (1/2 dM_v/dt v - (nle_v - S^T G)) = 0``: the scalar form of the skew symmetry of
    ``dM/dt - 2 C`` (V-2), valid for holonomic and nonholonomic models (constraint forces do no
    work).  dM_v/dt by a 4th-order central difference along q' = S(q) v."""
    h = 1e-5
    for _ in range(50):
        q, v = _state(any_model, rng)
        P = _params(any_model, rng)
        qd = _qdot(any_model, q, v, P)

        def Mv(t):
            return any_model.reduced_mass_matrix(q + t * qd, P)

        Md = (-Mv(2 * h) + 8 * Mv(h) - 8 * Mv(-h) + Mv(-2 * h)) / (12 * h)
        S = any_model.velocity_map(q, P)
        c = any_model.reduced_nonlinear_effects(q, v, P) - S.T @ any_model.gravity(q, P)
        lhs, rhs = 0.5 * v @ Md @ v, v @ c
        assert abs(lhs - rhs) <= 1e-7 * max(1.0, abs(rhs)), (lhs, rhs)


def test_mass_matrix_matches_kinetic_energy(any_model, rng):
    """M from the CRBA against T from body velocities (an independent formula in the energy
    channel): ``energy(q, v) - energy(q, 0) = 1/2 v^T M_v v``."""
    for _ in range(50):
        q, v = _state(any_model, rng)
        P = _params(any_model, rng)
        T = any_model.energy(q, v, P) - any_model.energy(q, np.zeros(any_model.nv), P)
        Mv = any_model.reduced_mass_matrix(q, P)
        assert abs(T - 0.5 * v @ Mv @ v) <= 1e-10 * max(1.0, abs(T))


def _passive(model, dt, t_final=0.6, seed=3):
    """Open loop, zero torques, no contact, no dampers: a conservative system."""
    rng = np.random.default_rng(seed)
    q, v = _state(model, rng, scale=0.5)
    undamped = {f"plant.{k}": 0.0 for k, u in model.parameter_units.items() if "*s/" in u}
    cfg = smic.Config.from_dict({"model": model.name})
    over = {"environment.surface.enabled": False, "sim.record_every": 1, "sim.dt": dt,
            "sim.t_final": t_final, "sim.start": "given", "sim.q0": list(q),
            "sim.qd0": list(v), **undamped,
            # nothing holds a passive arm inside its URDF ranges (spatial4's j4 spins past its
            # 5 rad/s <limit>): the energy check is about the integrator, not the limits
            "sim.limits": "off"}
    return smic.simulate(cfg, over, u_fixed=np.zeros(model.nslow))


def test_v4_energy_conserved_with_rk4_order(any_model):
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        E = _passive(any_model, dt)["energy"]
        errs.append(np.max(np.abs(E - E[0])))
    errs = np.array(errs)
    orders = np.log2(errs[:-1] / errs[1:])
    # fourth order until round-off: the smallest error may already be at the float64 floor
    floor = 1e-11 * max(1.0, abs(E[0]))
    assert np.all((orders >= 3.5) | (errs[1:] < floor)), (errs, orders)
    assert errs[-1] / max(1.0, abs(E[0])) < 1e-6
