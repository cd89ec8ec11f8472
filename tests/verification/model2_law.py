"""The model-2 SMIC law re-evaluated in NumPy from a run's recorded channels.

Equations of docs/method.md §1.6–§1.10; used by ``test_model2_controller_identities.py`` and
``test_d3_null_space_damping.py``.  Nothing here calls the generated law (``cl_rhs*``): the
equations (14), (15), (18), (19), (22)–(24) and the null-space term [D-3] are typed from
docs/method.md; the model terms come from the generated model functions through the public
:class:`smic.Model` API (``task``, ``task_jacobian``, ``task_jdqd``), which other tests check
against independent derivations (V-3, Pinocchio).

Reference rates: the run records x_d only, so x_d' and x_d'' are central differences of it at
the full step (``sim.record_every = 1``); their error is O(h^2) away from the instants where a
reference quintic ends (a jump in jerk), which :func:`smooth_samples` leaves out.

Shapes: T samples, m = 5 task rows, nv = 9 state velocities (3 fast, then the 6 slow ones
``nu``); SI units (rad and m for the task rows, N for forces).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import smic


@dataclass
class Gains:
    """The controller gains of a run (``controller.*``), (18) computed here from the targets."""

    F1: np.ndarray  # (m, m) 1/s
    F2: np.ndarray  # (m, m)
    A: np.ndarray  # (m, m) 1/s
    M_m: np.ndarray  # (m, m)
    B_m: np.ndarray  # (m, m) 1/s
    K_m: np.ndarray  # (m, m) 1/s^2
    K_f: np.ndarray  # (m, m) m/(N s^2)
    k_s: np.ndarray  # (m,) sliding gain k of (19)
    beta: np.ndarray  # (m,) integral sliding gain of (19)
    phi: np.ndarray  # (m,) boundary layer width of (20)
    k_m: float  # damped least-squares regularisation of (24)
    K_N: float  # null-space damping [D-3], 1/s

    @classmethod
    def of(cls, controller) -> "Gains":
        get = lambda k: np.array(getattr(controller, k), dtype=float)  # noqa: E731
        return cls(*(get(k) for k in ("F1", "F2", "A", "M_m", "B_m", "K_m", "K_f", "k_s",
                                        "beta", "phi")),
                   float(controller.k_m), float(controller.K_N))

    @property
    def compensator(self):
        """(K1, K2, K3) of (18), each (m, m)."""
        F2i, Mi = np.linalg.inv(self.F2), np.linalg.inv(self.M_m)
        K1 = F2i @ Mi @ self.K_m + self.A @ F2i @ self.F1
        K2 = F2i @ Mi @ self.B_m - F2i @ self.F1 + self.A @ F2i
        K3 = F2i @ Mi @ self.K_f
        return K1, K2, K3


@dataclass
class Recorded:
    """The channels of one run, stacked; rows are samples."""

    t: np.ndarray  # (T,) s
    h: float  # sample interval, s
    q: np.ndarray  # (T, nq)
    v: np.ndarray  # (T, nv) state velocities: y' then nu
    e: np.ndarray  # (T, m) task error, angle rows wrapped
    s: np.ndarray  # (T, m) sliding variable (14)
    zc: np.ndarray  # (T, m) compensator state Z_c (15)
    Is: np.ndarray  # (T, m) integral of s
    xd: np.ndarray  # (T, m) reference x_d
    F: np.ndarray  # (T, m) measured contact force in task coordinates, N
    F_d: np.ndarray  # (m,) desired task force, N
    ny: int

    @property
    def nu(self) -> np.ndarray:
        """Slow quasi-velocities (T, nslow): wheel and joint rates [rad/s]."""
        return self.v[:, self.ny:]


def recorded(r, model: smic.Model) -> Recorded:
    """Stack the channels of result ``r`` by role; the task force is F_n n on the position rows.

    Model 2 (§3.8): the contact force F_n acts along the surface normal n at p_e, so its task
    coordinates are zero on the angle rows and F_n n on the three end-effector rows.
    """
    cols = lambda role, names: np.column_stack(  # noqa: E731
        [np.asarray(r[model.channel(role, n)], dtype=float) for n in names])
    rows = model.task_rows
    t = np.asarray(r.time, dtype=float)
    h = float(t[1] - t[0])
    assert np.allclose(np.diff(t), h, rtol=1e-9, atol=0), "needs a uniform sample interval"
    position = ~np.array(model.task_angles)
    F = np.zeros((t.size, model.m))
    F[:, position] = np.asarray(r[model.channel("contact_force")])[:, None] * np.array(
        r.meta["normal"])[None, :]
    return Recorded(t, h, cols("coordinate", model.coordinates), cols("velocity", model.velocities),
                    cols("error", rows), cols("sliding", rows), cols("compensator", rows),
                    cols("sliding_integral", rows), cols("reference", rows), F,
                    np.array(r.config.task.F_d, dtype=float), model.ny)


def central(x: np.ndarray, k: np.ndarray, h: float) -> np.ndarray:
    """dx/dt at samples ``k`` by central differences, (len(k), ...)."""
    return (x[k + 1] - x[k - 1]) / (2 * h)


def second(x: np.ndarray, k: np.ndarray, h: float) -> np.ndarray:
    """d2x/dt2 at samples ``k`` by central differences, (len(k), ...)."""
    return (x[k + 1] - 2 * x[k] + x[k - 1]) / h**2


def smooth_samples(rec: Recorded, config, stride: int, margin: int = 3) -> np.ndarray:
    """Sample indices (every ``stride``-th) at least ``margin`` samples from a non-smooth instant.

    Non-smooth: the start and end of each reference move ``(t0, target, T)`` and velocity blend
    ``(t0, dv, T)`` (x_d''' jumps there), first touch and every loss or regain of contact (the
    contact force has a kink), and the ends of the record (no neighbours for differences).
    """
    kinks = [t for row in config.task.reference for t0, _, T in row.moves + row.blends
             for t in (t0, t0 + T)]
    in_contact = np.any(rec.F != 0.0, axis=1)
    kinks += list(rec.t[1:][np.diff(in_contact.astype(int)) != 0])
    k = np.arange(margin, rec.t.size - margin, stride)
    far = np.all(np.abs(rec.t[k, None] - np.array(kinks)[None, :]) > margin * rec.h, axis=1) \
        if kinks else np.ones(k.size, bool)
    return k[far]


def wrap(angle: np.ndarray) -> np.ndarray:
    """Wrap to (-pi, pi]."""
    return angle - 2 * np.pi * np.ceil((angle - np.pi) / (2 * np.pi))


@dataclass
class LawAt:
    """The law's terms at one recorded sample (controller configuration q_k = measured q)."""

    J: np.ndarray  # (m, nslow) task Jacobian w.r.t. nu
    ed: np.ndarray  # (m,) e' = J nu - x_d' (21), no y' [D-6]
    jd: np.ndarray  # (m,) J' nu with y' = 0 (21)
    L_s: np.ndarray  # (m,) (23)
    F_s: np.ndarray  # (m,) F(s) = k sat(s/phi) + beta I_s (19)
    range_acc: np.ndarray  # (nslow,) -J# (L_s + J' nu), (22) with (24)
    null_acc: np.ndarray  # (nslow,) -(I - J+ J) K_N nu [D-3]


def law_at(model: smic.Model, p: np.ndarray, plant, rec: Recorded, k: int, g: Gains) -> LawAt:
    """Evaluate (21)–(24) and [D-3] at sample ``k`` from the recorded states and references.

    ``p`` is the plant's parameter vector (the controller's model is the plant's), ``plant`` the
    ``config.plant`` overrides for the :class:`smic.Model` helpers.
    """
    h, nu = rec.h, rec.nu[k]
    idx = np.array([k])
    xd_dot, xd_ddot = central(rec.xd, idx, h)[0], second(rec.xd, idx, h)[0]
    J = model.task_jacobian(rec.q[k], plant)
    ed = J @ nu - xd_dot
    jd = model.evaluate("task_jdqd", rec.q[k], np.concatenate([np.zeros(rec.ny), nu]), p)[0][:, 0]
    K1, K2, K3 = g.compensator
    ef = rec.F[k] - rec.F_d
    F_s = g.k_s * np.clip(rec.s[k] / g.phi, -1.0, 1.0) + g.beta * rec.Is[k]
    L_s = (g.F2 @ g.A @ rec.zc[k] + g.F2 @ K1 @ rec.e[k] + (g.F1 + g.F2 @ K2) @ ed
           + g.F2 @ K3 @ ef - xd_ddot + F_s)
    m = J.shape[0]
    range_acc = -J.T @ np.linalg.solve(J @ J.T + g.k_m * np.eye(m), L_s + jd)
    null_acc = -null_projector(J) @ (g.K_N * nu)
    return LawAt(J, ed, jd, L_s, F_s, range_acc, null_acc)


def null_projector(J: np.ndarray) -> np.ndarray:
    """I - J+ J with the exact pseudo-inverse J+ = J^T (J J^T)^-1, (nslow, nslow)."""
    return np.eye(J.shape[1]) - J.T @ np.linalg.solve(J @ J.T, J)
