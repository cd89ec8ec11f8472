"""Write the core inputs of smic scenarios as case files for the C++ tests (and run them).

A case file is ``model NAME`` on its first line, then the scenario's
:class:`smic._core.RunOptions` in their own text serialisation (``RunOptions.to_text()``, read
back by ``smic::from_text``): exactly the options ``smic.prepare`` gives ``_core.simulate``, so
the C++ tests run the scenarios the users run, with no field or parameter written twice.

Usage::

    python cpp/tests/make_case.py --dir CASES [--t-final 2.0] [--run path/to/smic_cpp_tests]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path


def write_case(path, cfg) -> Path:
    """Write the case file of config ``cfg`` to ``path``; return the path."""
    import smic

    path = Path(path)
    path.write_text(f"model {cfg.model}\n" + smic.prepare(cfg).options.to_text())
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
