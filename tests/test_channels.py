"""Channels named by role (``smic_codegen/channels.py``), the manifest's ``roles`` section and the
quasi-static channels ``qs.<flexible coordinate>``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import smic
from smic.exceptions import ConfigError


def _defaults(model, layout) -> np.ndarray:
    """The vector of a manifest layout (``pc``, ``pe``) filled with its entries' defaults."""
    lay = model.layouts[layout]
    v = np.zeros(lay["size"])
    for e in lay["entries"]:
        n = math.prod(e["shape"])
        v[e["offset"]:e["offset"] + n] = e["default"]
    return v


def _aux(model, fn, x, ref=None, pe=None):
    """The aux output (naux,) of ``fn`` at state x, default gains, plant = controller model."""
    p = model.parameter_vector()
    ref = np.zeros(4 * model.m) if ref is None else ref
    pe = _defaults(model, "pe") if pe is None else pe
    return model.evaluate(fn, x, ref, np.zeros(3 * model.ny), p, p, _defaults(model, "pc"), pe,
                          np.zeros(1 + model.nslow))[1][:, 0]


def _aux_index(model, channel) -> int:
    return model.channels.index(channel) - (model.nq + model.nv + 2 * model.m)


# ----------------------------------------------------------------------------- roles
def test_roles_name_the_channels(any_model):
    m = any_model
    roles = m.roles
    assert m.task_rows == tuple(r["name"] for r in roles["task_rows"]) and len(m.task_rows) == m.m
    assert m.actuated == m.velocities[m.ny:]
    assert m.flexible == m.coordinates[:m.ny]
    assert [a["channel"] for a in roles["actuated"]] == [m.channel("input", c) for c in m.actuated]
    per_member = {"error": m.task_rows, "reference": m.task_rows, "sliding": m.task_rows,
                  "compensator": m.task_rows, "sliding_integral": m.task_rows,
                  "input": m.actuated, "quasi_static": m.flexible, "end_effector": m.ee_axes,
                  "coordinate": m.coordinates, "velocity": m.velocities}
    named = [m.channel(role, n) for role, names in per_member.items() for n in names]
    named += [m.channel(r) for r in ("contact_force", "energy", "sigma_min")]
    # every channel has exactly one (role, member), and every role's table is covered
    assert sorted(named) == sorted(m.channels)
    assert set(roles["channels"]) == set(per_member) | {"contact_force", "energy", "sigma_min"}
    for row, unit in zip(m.task_rows, m.task_units):
        assert m.channel_units[m.channels.index(m.channel("error", row))] == unit
        assert m.channel_units[m.channels.index(m.channel("sliding", row))] == unit + "/s"
    # the same surfaces as the description the model was generated from
    assert roles["contact_surfaces"] == m.manifest["spec"].get("contact_surfaces", [])
    for c, unit in zip(m.flexible, m.coordinate_units):
        assert m.channel_units[m.channels.index(m.channel("quasi_static", c))] == unit


def test_model1_channel_names(model1):
    assert model1.channel("error", "x_e") == "e.x_e"
    assert model1.channel("reference", "x_b") == "xd.x_b"
    assert model1.channel("compensator", "y_e") == "zc.y_e"
    assert model1.channel("input", "x") == "u.x"
    assert model1.channel("quasi_static", "y") == "qs.y"
    assert model1.channel("contact_force") == "f.contact"
    assert model1.task_angles == (False, False, False)
    assert model1.contact_surfaces == {}  # the scenarios place the surfaces


def test_model2_angle_rows():
    m2 = smic.get_model("model2")
    assert m2.task_angles == tuple(r in ("heading", "pitch") for r in m2.task_rows)


@pytest.mark.parametrize("args,words", [
    (("errors", "x_e"), ["role = 'errors'", "did you mean 'error'", "allowed: coordinate"]),
    (("error", "x_d"), ["'error'", "name = 'x_d'", "allowed: x_e, y_e, x_b"]),
    (("error", None), ["'error'", "name = None"]),
    (("energy", "x"), ["'energy'", "takes no name", "'x'"]),
])
def test_channel_lookup_errors_name_the_value(model1, args, words):
    with pytest.raises(ConfigError) as exc:
        model1.channel(*args)
    for w in words:
        assert w in str(exc.value)


# ----------------------------------------------------------------------------- angle rows
def test_angle_row_errors_are_wrapped():
    """e.<row> of an angle row lies in (-pi, pi] and is congruent to x_t - x_d mod 2 pi; a
    length row (x_e) with the same offset is not wrapped (so the check can fail)."""
    m2 = smic.get_model("model2")
    x = np.zeros(m2.nq + m2.nv + 2 * m2.m)
    x[m2.ny:m2.nq] = 0.3  # a generic pose of the slow coordinates
    xt = m2.task(x[:m2.nq])
    for offset in (0.5, math.pi - 1e-6, -(math.pi - 1e-6), 3 * math.pi + 0.2, -5.5, 40.0):
        ref = np.zeros(4 * m2.m)
        ref[:m2.m] = xt + offset
        aux = _aux(m2, "cl_rhs_aux", x, ref)
        want = -offset - 2 * math.pi * math.ceil((-offset - math.pi) / (2 * math.pi))
        for row, angle in zip(m2.task_rows, m2.task_angles):
            e = aux[_aux_index(m2, m2.channel("error", row))]
            if angle:
                assert -math.pi < e <= math.pi and abs(e - want) < 1e-9, (row, offset, e)
            else:
                assert abs(e + offset) < 1e-9, (row, offset, e)


# ----------------------------------------------------------------------------- qs.<c>
@pytest.mark.parametrize("run", ["wall_run", "roof_run"])
def test_model1_quasi_static_equals_the_closed_form(run, request):
    """qs.y = y_st - F_n n_y / k with y_st = -(m_b + m1 + m2) g / k (the paper's y_eq), at every
    recorded sample of a wall and a roof run; with the contact term's sign flipped the same
    check fails (the contact term is exercised, not 0)."""
    r = request.getfixturevalue(run)
    P = r.config.plant
    y_st = -(P["m_b"] + P["m1"] + P["m2"]) * P["g"] / P["k"]
    contact = r["f.contact"] * r.meta["normal"][1] / P["k"]
    qs = r["qs.y"]
    assert np.max(np.abs(qs - (y_st - contact))) <= 1e-12
    assert np.max(np.abs(contact)) > 1e-4 if run == "roof_run" else np.all(contact == 0.0)
    wrong = y_st + contact
    if run == "roof_run":
        assert np.max(np.abs(qs - wrong)) > 1e-4
    # the measured y vibrates about it: qs is not a copy of the state
    assert np.max(np.abs(qs - r["q.y"])) > 1e-6


def test_model1_quasi_static_on_the_wall_has_no_contact_term(model1):
    """On the wall (normal along x) the contact force does not act on y: qs.y = y_st; pushing on
    a roof at the same state moves it by F_n / k."""
    x = np.zeros(model1.nq + model1.nv + 2 * model1.m)
    x[:4] = [0.0, 0.0, math.radians(60.0), math.radians(30.0)]
    P = model1.parameters
    y_st = -(P["m_b"] + P["m1"] + P["m2"]) * P["g"] / P["k"]
    pe = _defaults(model1, "pe")
    lay = {e["name"]: e["offset"] for e in model1.layouts["pe"]["entries"]}
    ee = model1.end_effector(x[:4])
    pe[lay["K_w"]] = 1000.0
    i = _aux_index(model1, "qs.y")
    for normal, F_n_y in (((1.0, 0.0), 0.0), ((0.0, 1.0), 1000.0 * 0.01)):
        pe[lay["normal"]:lay["normal"] + 2] = normal
        pe[lay["position"]:lay["position"] + 2] = ee - 0.01 * np.array(normal)  # 10 mm deep
        aux = _aux(model1, "cl_rhs_aux", x, pe=pe)
        assert aux[_aux_index(model1, "f.contact")] == pytest.approx(10.0, rel=1e-12)
        assert abs(aux[i] - (y_st - F_n_y / P["k"])) <= 1e-15


def _flexible_models():
    return [n for n in smic.list_models() if smic.get_model(n).ny > 0 and n != "model1"]


@pytest.mark.parametrize("name", _flexible_models())
def test_quasi_static_is_the_static_equilibrium(name):
    """Without contact, at the static equilibrium of Model.static_equilibrium qs.<c> = q_c for
    every flexible c, in every aux variant; from y moved off it, qs still gives the equilibrium
    (Newton from the measured y), while the moved y does not pass the same check."""
    m = smic.get_model(name)
    rng = np.random.default_rng(3)
    q0 = np.zeros(m.nq)
    q0[m.ny:] = rng.uniform(-0.5, 0.5, m.nq - m.ny)
    q_eq = m.static_equilibrium(q0)
    x = np.zeros(m.nq + m.nv + 2 * m.m)
    idx = [_aux_index(m, m.channel("quasi_static", c)) for c in m.flexible]
    for fn in ("cl_rhs_aux", "cl_rhs_nominal_aux", "cl_rhs_rigid_aux"):
        x[:m.nq] = q_eq
        np.testing.assert_allclose(_aux(m, fn, x)[idx], q_eq[:m.ny], rtol=0, atol=1e-12)
        x[:m.ny] += 1e-3 * rng.uniform(-1, 1, m.ny)
        qs = _aux(m, fn, x)[idx]
        np.testing.assert_allclose(qs, q_eq[:m.ny], rtol=0, atol=1e-10)
        assert np.max(np.abs(x[:m.ny] - q_eq[:m.ny])) > 1e-5
