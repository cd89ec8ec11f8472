"""A contact surface with an oblique 3-D normal (``contact.contact``): the force is along the
normal, its size the penetration along it, and its generalized force the negative gradient of
the surface potential ``K_w delta^2 / 2`` (central differences of the end-effector position)."""

from __future__ import annotations

import numpy as np
import pytest

ca = pytest.importorskip("casadi")
from codegen_helpers import ROOT  # noqa: E402
from smic_codegen.closed_loop import Symbols  # noqa: E402
from smic_codegen.contact import contact  # noqa: E402
from smic_codegen.spec import ModelSpec  # noqa: E402
from smic_codegen.spec_model import SpecDescription  # noqa: E402
from smic_codegen.terms import ModelTerms  # noqa: E402

K_W = 5000.0


@pytest.fixture(scope="module")
def oblique_contact():
    spec = ModelSpec.from_toml(ROOT / "tests" / "data" / "spatial4_on_flexible_base.toml")
    d = SpecDescription(spec)
    assert d.ee_axes == ("x", "y", "z")
    S = Symbols(d)
    terms = ModelTerms(d, S)
    pe, Fn, f_env, Qc = contact(terms, S.E, S.q, S.v, S.p)
    f = ca.Function("c", [S.q, S.v, S.p, S.pe], [pe, Fn, f_env, Qc])
    p = np.array([x.default for x in spec.all_parameters])
    return d, f, terms, p


def test_oblique_normal_force_and_generalized_force(oblique_contact, rng):
    d, f, terms, p = oblique_contact
    n = np.array([0.6, -0.48, 0.64])  # unit, no zero component
    assert abs(np.linalg.norm(n) - 1) < 1e-15
    q = rng.uniform(-0.5, 0.5, d.nq)
    v = np.zeros(d.nv)  # no damper term
    pe0 = np.array(terms.f_pe(q, p)).ravel()
    depth = 0.004
    pw = pe0 - depth * n  # the surface point: the end effector is 4 mm inside
    env = np.concatenate([n, pw, [K_W, 0.0]])
    pe, Fn, f_env, Qc = (np.array(x).ravel() for x in f(q, v, p, env))
    Fn = Fn[0]
    assert Fn == pytest.approx(K_W * depth, rel=1e-12)
    np.testing.assert_allclose(f_env, Fn * n, rtol=0, atol=1e-12)

    def potential(qq):
        delta = n @ (np.array(terms.f_pe(qq, p)).ravel() - pw)
        return 0.5 * K_W * max(delta, 0.0) ** 2
    h = 1e-6
    grad = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h)
                     for e in np.eye(d.nq)])
    np.testing.assert_allclose(Qc, -grad, rtol=0, atol=1e-6 * np.abs(grad).max())
    assert np.abs(grad).max() > 1.0  # not vacuous
    # the plane moved 4 mm beyond the end effector: no force (a unilateral contact)
    env_out = np.concatenate([n, pe0 + depth * n, [K_W, 0.0]])
    assert float(f(q, v, p, env_out)[1]) == 0.0  # a 1x1 DM


def test_surface_damper_pushes_and_never_pulls(oblique_contact, rng):
    """``F_n = max(0, K_w delta + c_w delta')`` while penetrating: a damped surface pushes
    harder on a tool moving in and lets go of a tool pulling out fast, never pulling it back
    (a damper alone would: ``c_w delta' < -K_w delta``)."""
    d, f, terms, p = oblique_contact
    n = np.array([0.6, -0.48, 0.64])
    q = rng.uniform(-0.5, 0.5, d.nq)
    pe0 = np.array(terms.f_pe(q, p)).ravel()
    depth, c_w = 0.004, 3000.0
    env = np.concatenate([n, pe0 - depth * n, [K_W, c_w]])
    h = 1e-6  # the normal velocity per unit v, n . d pe / dq (S = I: a holonomic model)
    grad = np.array([n @ (np.array(terms.f_pe(q + h * e, p)).ravel()
                          - np.array(terms.f_pe(q - h * e, p)).ravel()) / (2 * h)
                     for e in np.eye(d.nq)])
    v_in = grad / (grad @ grad) * 0.05  # the tool moves 5 cm/s into the surface
    Fn_in = float(f(q, v_in, p, env)[1])
    assert Fn_in == pytest.approx(K_W * depth + c_w * 0.05, rel=1e-6)
    Fn_out = float(f(q, -v_in, p, env)[1])  # 5 cm/s out: K_w delta + c_w delta' = -130 N
    assert K_W * depth - c_w * 0.05 < -100.0
    assert Fn_out == 0.0
