"""One step of the exported controller next to one closed-loop RK4 step (issue 16).

For model 1 and model 2 (their wall scenarios at a 1 ms control period), exports the controller
with its harness (``smic.export_controller``), compiles ``bench/controller_step.c`` against it
with smic's flags for generated C, and times, alternately in one process, one controller step
(contact measurement + law + state update) and one RK4 step of the closed loop the harness runs
(four calls of the generated closed-loop right-hand side).  Prints the medians and their ratio.

    python bench/controller_step.py [--repetitions 15] [--steps 2000]
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import smic
from smic.compile import C_FLAGS

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repetitions", type=int, default=15)
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    print(f"{'model':8s} {'controller step':>16s} {'closed-loop RK4 step':>21s} {'ratio':>7s}")
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in ("model1-wall", "model2-wall"):
            cfg = smic.scenario(scenario).replace({"sim.control_period": 1e-3})
            exp = smic.export_controller(cfg, Path(tmp) / scenario, harness=True)
            d = exp.directory
            exe = d / "bench"
            subprocess.run(["cc", *C_FLAGS, "-std=c99", f"-DCTRL={exp.prefix}", f"-DCTRL_UPPER={exp.prefix.upper()}",
                            f"-I{d}",
                            f"-I{d / 'harness'}", str(HERE / "controller_step.c"),
                            str(d / f"{exp.prefix}.c"), str(d / f"{exp.prefix}_law.c"),
                            str(d / "harness" / f"{exp.prefix}_plant.c"), "-o", str(exe),
                            "-lm"], check=True)
            out = subprocess.run([str(exe), str(args.repetitions), str(args.steps)], check=True,
                                 capture_output=True, text=True).stdout.split()
            ctrl_ns, rk4_ns = float(out[0]), float(out[1])
            print(f"{cfg.model:8s} {ctrl_ns:13.0f} ns {rk4_ns:18.0f} ns {ctrl_ns / rk4_ns:7.2f}")


if __name__ == "__main__":
    main()
