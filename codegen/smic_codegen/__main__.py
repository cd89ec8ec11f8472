"""``python -m smic_codegen --out DIR [--models NAME ...] [--list] [--list-sources]``: generate C
for the models."""

from __future__ import annotations

import argparse
import sys
import time


def main(argv=None) -> int:
    from .registry import MODELS

    ap = argparse.ArgumentParser(prog="python -m smic_codegen", description=__doc__)
    ap.add_argument("--out", help="output directory (the build tree)")
    ap.add_argument("--models", nargs="*", default=["all"], help="model names (default: all)")
    ap.add_argument("--lanes", action="store_true",
                    help="also the lane forms of the stage functions (cmake -DSMIC_LANES=ON)")
    ap.add_argument("--lane-widths", default=None,
                    help="with --lanes: comma-separated widths (default: all of "
                         "smic_codegen.lanes.WIDTHS; cmake -DSMIC_LANE_WIDTHS=...)")
    ap.add_argument("--isa-tiers", default="",
                    help="comma-separated instruction-set tiers of the stage units' twins "
                         "(smic_codegen.sources.ISA_TIERS; cmake -DSMIC_ISA_TIERS=...)")
    ap.add_argument("--list", action="store_true", help="print the registered models and exit")
    ap.add_argument("--print-sources", action="store_true",
                    help="print the generated C sources, one per line (for CMake)")
    ap.add_argument("--list-sources", action="store_true",
                    help="print, without generating, one line per C file of the models: "
                         "path|flags (for CMake; the files --out DIR would write)")
    a = ap.parse_args(argv)

    def tiers(text):
        from .sources import parse_tiers

        try:
            return parse_tiers(text)
        except ValueError as e:
            ap.error(f"--isa-tiers: {e}")

    if a.list:
        print("\n".join(MODELS))
        return 0
    if not a.out:
        ap.error("--out is required")
    if a.list_sources:  # no CasADi: CMake runs this at configure time
        from pathlib import Path

        from .sources import planned_sources

        names = list(MODELS) if a.models == ["all"] else a.models
        for path, flags in planned_sources(Path(a.out), names, a.lanes, tiers(a.isa_tiers)):
            print(f"{path}|{' '.join(flags)}")
        return 0
    unknown = [m for m in a.models if m != "all" and m not in MODELS]
    if unknown:
        ap.error(f"unknown model(s) {unknown}; registered: {sorted(MODELS)}")
    from .emit import generate

    t0 = time.perf_counter()
    widths = None
    if a.lane_widths:
        try:
            widths = tuple(int(w) for w in a.lane_widths.split(","))
        except ValueError:
            ap.error(f"--lane-widths {a.lane_widths!r}: expected comma-separated integers")
    sources = generate(a.out, a.models, lanes=a.lanes, widths=widths, tiers=tiers(a.isa_tiers))
    if a.print_sources:
        print("\n".join(str(s) for s in sources))
    else:
        print(f"smic_codegen: wrote {len(sources)} C files to {a.out} "
              f"in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
