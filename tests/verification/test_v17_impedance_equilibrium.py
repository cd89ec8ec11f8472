"""V-17: with x_d = x_w + F_d/K_w the steady state is e = 0 and F = F_d for any K_m and K_f.

Both model-1 cases (the wall along +x, the roof along +y), the contact row's K_m in
{25, 100, 400} and K_f in {0, 0.02, 0.1} (B_m for a contact damping ratio of 0.9), 10 s each.
The equilibrium is checked at every sample from t_c + 3 s to the end (not at the last sample
only), and contact must never be lost after the first 50 ms.  The mutation places the surface
at x_d itself: the impedance equilibrium then sits elsewhere and the check fails.

Cost: 18 runs of 10 s at the default step in the core, about 4 s.
"""

from __future__ import annotations

import numpy as np
import pytest

import smic

CASES = {"model1-wall": "x_e", "model1-roof": "y_e"}  # scenario -> contact task row
E_TOL = 1e-6  # m: measured <= 3.2e-8 (wall) over the grid
F_TOL = 1e-3  # N: measured <= 3.2e-5 (wall); F = K_w (penetration), 1 um is 1 mN


def _run(case, K_m, K_f, overrides=None):
    cfg = smic.scenario(case)
    m = smic.get_model(cfg.model)
    i = list(m.task_rows).index(CASES[case])
    c = cfg.controller
    Km, Kf, B = (np.diag(np.array(getattr(c, k), dtype=float)).copy()  # diagonal gains
                 for k in ("K_m", "K_f", "B_m"))
    K_w = cfg.environment.surface.stiffness
    Km[i], Kf[i], B[i] = K_m, K_f, 2 * 0.9 * np.sqrt(K_m + K_f * K_w)
    ov = {"controller.K_m": list(Km), "controller.K_f": list(Kf), "controller.B_m": list(B),
          "sim.t_final": 10.0, "sim.record_every": 10}
    r = smic.simulate(cfg, {**ov, **(overrides or {})})
    assert r.success, r.message
    return r, m.channel("error", CASES[case]), float(np.linalg.norm(cfg.task.F_d))


def _equilibrium_errors(r, e_channel, F_d):
    """(max |e|, max |F - F_d|) over t >= t_c + 3 s, and whether contact was lost after t_c."""
    t, F = r.time, np.asarray(r["f.contact"])
    assert np.any(F > 0), "no contact"
    t_c = t[np.argmax(F > 0)]
    late = t >= t_c + 3.0
    assert np.count_nonzero(late) > 100  # the check covers seconds of the run
    lost = bool(np.any(F[t >= t_c + 0.05] <= 0.0))
    return (float(np.max(np.abs(np.asarray(r[e_channel])[late]))),
            float(np.max(np.abs(F[late] - F_d))), lost)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("K_m", [25.0, 100.0, 400.0])
@pytest.mark.parametrize("K_f", [0.0, 0.02, 0.1])
def test_v17_impedance_equilibrium(case, K_m, K_f):
    r, e_channel, F_d = _run(case, K_m, K_f)
    e_max, f_max, lost = _equilibrium_errors(r, e_channel, F_d)
    assert not lost
    assert e_max <= E_TOL, (case, K_m, K_f, e_max)
    assert f_max <= F_TOL, (case, K_m, K_f, f_max)


@pytest.mark.parametrize("case", list(CASES))
def test_a_surface_at_x_d_breaks_the_equilibrium(case):
    """The check can fail: the surface moved by F_d/K_w onto x_d (default gains)."""
    cfg = smic.scenario(case)
    s = cfg.environment.surface
    moved = s.offset + float(np.linalg.norm(cfg.task.F_d)) / s.stiffness
    with pytest.warns(smic.SettingWarning, match="the force will settle near"):  # said first
        r, e_channel, F_d = _run(case, 100.0, 0.02, {"environment.surface.offset": moved})
    e_max, f_max, _ = _equilibrium_errors(r, e_channel, F_d)
    assert e_max > 100 * E_TOL and f_max > 100 * F_TOL, (e_max, f_max)
