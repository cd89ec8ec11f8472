"""The reference profile x_d(t) of the core (``cpp/src/data.cpp`` ``eval_reference``) for peers.

Every task row: ``x0 + v0 t + sum_j dv_j T_j [Si(u_j) + max(s_j - 1, 0)]`` (velocity blends;
position moves add ``dx_j S(u_j)``) with
``s_j = (t - t_j) / T_j``, ``u_j = min(s_j, 1)`` and only blends with ``t > t_j`` counted, the
quintic smoothstep ``S(u) = 10u^3 - 15u^4 + 6u^5``, its integral ``Si(u) = 2.5u^4 - 3u^5 + u^6``
and slope ``S'(u) = 30u^2 - 60u^3 + 30u^4``.  The operations are written in the core's order so
that the NumPy peer reproduces the core's reference to the last bit.
"""

from __future__ import annotations

import numpy as np

from smic import _core


def reference(run, t: float):
    """x_d, x_d_dot, x_d_ddot and F_d at time ``t`` (float) for a :class:`smic.simulate.RunInputs`.

    Returns
    -------
    ref : ndarray (4 m,)
        ``[x_d, x_d_dot, x_d_ddot, F_d]`` in the task units (m, m/s, m/s^2, N).
    """
    m = len(run.ref_x0)
    xd = run.ref_x0 + run.ref_v0 * t
    vd = run.ref_v0.copy()
    ad = np.zeros(m)
    for b in run.blends:
        row, t0, dv, T = b[:4]
        kind = int(b[4]) if len(b) > 4 else 0
        if t <= t0:
            continue
        r = int(row)
        s = (t - t0) / T
        u = s if s < 1.0 else 1.0
        u2 = u * u
        u3 = u2 * u
        u4 = u3 * u
        S = 10 * u3 - 15 * u4 + 6 * u4 * u
        Si = 2.5 * u4 - 3 * u4 * u + u4 * u2
        dS = 30 * u2 - 60 * u3 + 30 * u4 if s < 1.0 else 0.0
        if kind == 0:  # velocity blend
            xd[r] += dv * T * (Si + (s - 1.0 if s > 1.0 else 0.0))
            vd[r] += dv * S
            ad[r] += dv * dS / T
        else:  # position move dv S(u)
            ddS = 60 * u - 180 * u2 + 120 * u3 if s < 1.0 else 0.0
            xd[r] += dv * S
            vd[r] += dv * dS / T
            ad[r] += dv * ddS / (T * T)
    return np.concatenate([xd, vd, ad, run.F_d])


def reference_casadi(run, t):
    """The same profile as a CasADi SX expression of the scalar symbol ``t`` (4 m,).

    The run's offsets, velocities and blends enter as numeric constants (they are data of the
    run, like ``Data::blends`` in the core).
    """
    import casadi as ca

    m = len(run.ref_x0)
    xd = [float(run.ref_x0[r]) + float(run.ref_v0[r]) * t for r in range(m)]
    vd = [ca.SX(float(run.ref_v0[r])) for r in range(m)]
    ad = [ca.SX(0.0) for _ in range(m)]
    for b in run.blends:
        row, t0, dv, T = (float(v) for v in b[:4])
        kind = int(b[4]) if len(b) > 4 else 0
        r = int(row)
        s = (t - t0) / T
        u = ca.fmax(ca.fmin(s, 1.0), 0.0)  # t <= t0: u = 0 adds exactly nothing, as the core
        u2 = u * u
        u3 = u2 * u
        u4 = u3 * u
        S = 10 * u3 - 15 * u4 + 6 * u4 * u
        Si = 2.5 * u4 - 3 * u4 * u + u4 * u2
        dS = ca.if_else(s < 1.0, 30 * u2 - 60 * u3 + 30 * u4, 0.0)
        if kind == 0:
            xd[r] = xd[r] + dv * T * (Si + ca.fmax(s - 1.0, 0.0))
            vd[r] = vd[r] + dv * S
            ad[r] = ad[r] + dv * dS / T
        else:
            ddS = ca.if_else(s < 1.0, 60 * u - 180 * u2 + 120 * u3, 0.0)
            xd[r] = xd[r] + dv * S
            vd[r] = vd[r] + dv * dS / T
            ad[r] = ad[r] + dv * ddS / (T * T)
    return ca.vertcat(*xd, *vd, *ad, *[float(f) for f in run.F_d])


def road(run, t: float, ny: int):
    """u_r, u_r_dot, u_r_ddot at time ``t`` (3 ny,), as ``eval_road`` in the core."""
    v = np.zeros(ny)
    vd = np.zeros(ny)
    vdd = np.zeros(ny)
    if t >= run.road_t0:
        if run.road_kind == _core.RoadKind.STEP:
            v = np.array(run.road_amp, dtype=float)
        elif run.road_kind == _core.RoadKind.SINE:
            w = 2.0 * np.pi * run.road_freq
            ph = w * (t - run.road_t0)
            v = run.road_amp * np.sin(ph)
            vd = run.road_amp * w * np.cos(ph)
            vdd = -run.road_amp * w * w * np.sin(ph)
    return np.concatenate([v, vd, vdd])
