"""Write the core inputs of smic scenarios as case files for the C++ tests (and run them).

A case file is text, one record per line: ``key count v1 ... vcount`` (``model NAME`` first).
The records are exactly :meth:`smic.simulate.RunInputs.core_kwargs` -- the arrays the Python
binding passes to ``_core.simulate`` -- plus ``blend_cols`` (columns of ``blends``) and, from the
manifest, ``dls_sigma`` / ``dls_k_m`` (the aux index of ``jac.sigma_min`` and the offset of ``k_m``
in ``pc``, which the binding looks up for the DLS check), so the C++ tests run the scenarios the
users run, with no parameter written twice.

Usage::

    python cpp/tests/make_case.py --dir CASES [--t-final 2.0] [--run path/to/smic_cpp_tests]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np


def write_case(path, cfg) -> Path:
    """Write the case file of config ``cfg`` to ``path``; return the path."""
    import smic

    run = smic.prepare(cfg)
    model = smic.get_model(cfg.model)
    lines = [f"model {cfg.model}"]
    nx = model.nq + model.nv + 2 * model.m
    if "jac.sigma_min" in model.channels:
        k_m = next(e for e in model.layouts["pc"]["entries"] if e["name"] == "k_m")
        lines.append(f"dls_sigma 1 {model.channels.index('jac.sigma_min') - nx}")
        lines.append(f"dls_k_m 1 {k_m['offset']}")
    for key, value in run.core_kwargs().items():
        a = np.asarray(value, dtype=float)
        if key == "blends":
            lines.append(f"blend_cols 1 {a.shape[1] if a.ndim == 2 else 0}")
        flat = a.ravel()
        lines.append(f"{key} {flat.size} " + " ".join(repr(float(v)) for v in flat))
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def write_cases(directory, t_final=None) -> list[Path]:
    """One case per built-in scenario (horizon ``t_final`` [s] if given)."""
    import smic

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name in smic.list_scenarios():
        cfg = smic.scenario(name)
        if t_final is not None:
            cfg = cfg.replace({"sim.t_final": t_final})
        out.append(write_case(directory / f"{name}.case", cfg))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", required=True, help="directory for the case files")
    ap.add_argument("--t-final", type=float, default=None, help="run horizon [s]")
    ap.add_argument("--run", default=None, help="C++ test executable to run on the cases")
    args = ap.parse_args(argv)
    cases = write_cases(args.dir, args.t_final)
    if args.run is None:
        print("\n".join(map(str, cases)))
        return 0
    return subprocess.run([args.run, *map(str, cases)]).returncode


if __name__ == "__main__":
    sys.exit(main())
