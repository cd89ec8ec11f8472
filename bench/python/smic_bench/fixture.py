"""Write the input file of the C++ microbenchmarks: the default scenario as the core sees it.

The C++ fixtures must not re-implement :func:`smic.prepare` (static equilibrium, gains (18),
stop blends, surface placement), so Python writes its result once, with every number printed
with 17 significant digits (bit-exact round trip), and ``bench/cpp/fixture.cpp`` reads it.

Format (text, one record per line, ``#`` starts a comment)::

    model <name>
    hash <content hash of the model's generated code>
    run.<field> <n> <v_1> ... <v_n>
    fn.<function>.<i> <n> <v_1> ... <v_n>

``run.*`` is the scenario's :class:`smic._core.RunOptions` in its own text serialisation
(``RunOptions.to_text()``, read back in C++ by ``smic::from_text``: every field, no list of
fields here); ``fn.<function>.<i>`` is input ``i`` of every generated function, evaluated on the
scenario's state at ``t_eval`` (in contact by default, so the contact branch is live).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import smic

from .reference import reference, road


def function_inputs(cfg, run, t_eval: float) -> dict:
    """``{function name: [input arrays]}`` for every generated function of ``cfg.model``.

    The closed-loop functions get ``(x, ref, road, p, pm, pc, pe, hold)`` at the recorded state
    of a run of ``cfg`` at ``t_eval``; the model terms get ``q``, ``v`` and ``qd = q'`` of that
    state, ``Thetadd`` from ``cl_rhs`` and the contact force on y as ``Qc1``.
    """
    model = smic.get_model(cfg.model)
    nq, nv, ny = model.nq, model.nv, model.ny
    nx = nq + nv + 2 * model.m
    steps = int(round(t_eval / cfg.sim.dt))
    r = smic.simulate(cfg, {"sim.t_final": steps * cfg.sim.dt, "sim.record_every": steps})
    x, t = np.array(r.data[-1, :nx]), float(r.time[-1])
    ref = reference(run, t)
    rd = road(run, t, ny)
    hold = np.zeros(1 + model.nslow)
    cl = [x, ref, rd, run.p, run.pm, run.pc, run.pe, hold]
    xdot = model.evaluate("cl_rhs", *cl)[0][:, 0]
    q, v = x[:nq], x[nq:nq + nv]
    # qd is q' (nq); it differs from the state velocities v (nv) for nonholonomic models
    qd = model.evaluate("qdot", q, v, run.p)[0][:, 0] if "qdot" in model.functions else v
    jname = "contact_jacobian_v" if "contact_jacobian_v" in model.functions else "contact_jacobian"
    Jc = model.evaluate(jname, q, run.p)[0]
    de = Jc.shape[0]
    normal = run.pe[:de]
    fn = float(r["f.contact"][-1])
    named = {"x": x, "ref": ref, "road": rd, "p": run.p, "pm": run.pm, "pc": run.pc,
             "pe": run.pe, "hold": hold, "q": q, "qd": qd, "v": v,
             "Thetadd": xdot[nq + ny:nq + nv], "Qc1": -(Jc.T @ (fn * normal))[:ny]}
    out = {}
    for f in model.manifest["functions"]:
        args = []
        for a in f["inputs"]:
            if a["name"] not in named:
                raise KeyError(f"bench fixture: no value for input {a['name']!r} of "
                               f"{f['name']}; known inputs: {', '.join(named)}")
            v = np.asarray(named[a["name"]], dtype=float).ravel()
            if v.size != a["size"]:
                raise ValueError(f"bench fixture: input {a['name']} of {f['name']} has "
                                 f"{v.size} values, the function needs {a['size']}")
            args.append(v)
        out[f["name"]] = args
    return out


def write_fixture(path, scenario: str = "model1-wall", t_eval: float = 4.5) -> Path:
    """Write the fixture file of ``scenario`` (default settings) to ``path``; return the path."""
    cfg = smic.scenario(scenario)
    run = smic.prepare(cfg)
    lines = [f"# smic C++ benchmark fixture: scenario {scenario}, function inputs at "
             f"t = {t_eval} s", f"model {cfg.model}",
             f"hash {run.meta['content_hash']}"]

    def rec(key, values):
        v = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
        lines.append(f"{key} {v.size} " + " ".join(f"{x:.17g}" for x in v))

    lines += [f"run.{line}" for line in run.options.to_text().splitlines()]
    for name, args in function_inputs(cfg, run, t_eval).items():
        for i, a in enumerate(args):
            rec(f"fn.{name}.{i}", a)
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path
