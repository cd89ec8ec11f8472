"""Generated C through the extension == the same CasADi functions evaluated in Python."""

from __future__ import annotations

import json

import numpy as np
import pytest


def _random_inputs(fn, rng, model):
    """Random inputs: states within +-1, parameters around the defaults (+-30 %)."""
    out = []
    p0 = np.array([float(e["default"]) for e in model.layouts["p"]["entries"]])
    for i in range(fn.n_in()):
        name, n = fn.name_in(i), fn.nnz_in(i)
        if name in ("p", "pm"):
            out.append(p0 * rng.uniform(0.7, 1.3, size=n))
        elif name == "pc":
            v = rng.uniform(-1, 1, size=n)
            lay = {e["name"]: e for e in model.layouts["pc"]["entries"]}
            m = model.m
            e = lay["phi"]
            v[e["offset"]:e["offset"] + m] = rng.uniform(0.02, 0.1, size=m)
            e = lay["F2"]  # keep F2 well conditioned (it is inverted in cl_init)
            v[e["offset"]:e["offset"] + m * m] = (np.eye(m) + 0.1 * rng.uniform(-1, 1, (m, m))).ravel()
            v[lay["k_m"]["offset"]] = 1e-3
            out.append(v)
        elif name == "pe":
            v = rng.uniform(-1, 1, size=n)
            lay = {e["name"]: e for e in model.layouts["pe"]["entries"]}
            v[lay["K_w"]["offset"]] = 1000.0
            v[lay["c_w"]["offset"]] = 5.0
            out.append(v)
        elif name in ("q", "x"):
            v = rng.uniform(-1, 1, size=n)
            v[:model.ny] *= 0.01  # small base deflections keep the suspension SPD
            out.append(v)
        else:
            out.append(rng.uniform(-1, 1, size=n))
    return out


def test_every_generated_function_matches_casadi(any_model, oracle, rng):
    fns = oracle[any_model.name]
    # a user model's library lacks the variant groups compiled on first use, nothing else
    variants = any_model.manifest["variants"]
    lazy = {f for g, names in variants["groups"].items() if g not in variants["built"]
            for f in names}
    assert set(fns) - lazy == set(any_model.functions)
    for name, fn in fns.items():
        if name in lazy:
            continue
        for _ in range(20):
            ins = _random_inputs(fn, rng, any_model)
            got = any_model.evaluate(name, *ins)
            want = fn(*ins)
            want = [want] if fn.n_out() == 1 else list(want)
            for g, w in zip(got, want):
                w = np.array(w)  # CasADi DM -> dense (rows, cols)
                # 1e-9, not round-off: the generated C's sin / cos are smic_codegen.vmath's
                # (< 1 ulp from the libm CasADi's VM calls), and the recorded channels'
                # conditioning (sigma_min sweeps, quasi-static Newton) amplify an ulp to 1e-11
                np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-12, err_msg=name)


def test_manifest_describes_the_compiled_functions(any_model):
    mf = any_model.manifest
    assert mf["name"] == any_model.name
    assert len(mf["content_hash"]) == 64
    assert mf["versions"]["casadi"]
    names = [f["name"] for f in mf["functions"]]
    assert names == list(any_model.functions)
    nq, nv, m = mf["dims"]["nq"], mf["dims"]["nv"], mf["dims"]["m"]
    assert mf["dims"]["nx"] == nq + nv + 2 * m
    assert len(any_model.channels) == mf["dims"]["nx"] + mf["dims"]["naux"]
    assert len(set(any_model.channels)) == len(any_model.channels)
    json.dumps(mf)  # serialisable


def test_model_function_errors_are_python_exceptions(model1):
    with pytest.raises(KeyError, match="no function"):
        model1.evaluate("not_a_function", np.zeros(4))
    with pytest.raises(ValueError, match="inputs"):
        model1.evaluate("M", np.zeros(4))
    with pytest.raises(ValueError, match="must have 4 values"):
        model1.evaluate("M", np.zeros(3), np.zeros(11))
