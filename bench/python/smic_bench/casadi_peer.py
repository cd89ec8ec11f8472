"""Peer 3: CasADi only.  The RK4 step as a CasADi Function of the same symbolic closed loop
(``codegen``'s ``cl_rhs*``), accumulated over the steps with ``mapaccum``; evaluated in CasADi's
virtual machine and compiled (its generated C at ``-O3``, loaded with ``casadi.external``).

The step is ``x_{k+1} = RK4(x_k, t_k)`` with the reference x_d(t) and the road input built
symbolically (:func:`smic_bench.reference.reference_casadi`), plant, controller and environment
parameters as inputs (as in the core), and the same right-hand side variant the core uses for
the run (``cl_rhs_nominal`` when ``RunInputs.nominal``, else ``cl_rhs``).  The peer gets the
general variant with every gain as an input, as a CasADi user would write the closed loop;
smic's build-time specialisations (``smic_codegen.variants``) are smic's own work.

The compiled peer is built with each of :data:`FLAG_SETS` and the fastest is reported: the best
flags found for either side (smic's generated C takes ``-O2 -fno-math-errno``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from smic import _core

from . import ROOT
from .reference import reference_casadi

def _smic_stage_flags() -> tuple:
    """smic's own flags of a user model's stage unit on this machine (its instruction-set tier
    included: smic.compile)."""
    from smic.compile import _unit_flags

    return tuple(_unit_flags()["stage"])


#: C flags the compiled peer is tried with (the fastest counts): the flags of the issue's
#: measurement (FMA contraction, this CPU only), the same with GCC's reciprocal division (what
#: smic's generated C does by hand, emit._reciprocal_divisions), smic's own (its tier, no
#: contraction), and CasADi's usual ``-O3``
FLAG_SETS = (("-O3", "-march=native", "-fno-math-errno"),
             ("-O3", "-march=native", "-fno-math-errno", "-freciprocal-math"),
             _smic_stage_flags(), ("-O3", "-DNDEBUG"))


def _codegen():
    path = str(ROOT / "codegen")
    if path not in sys.path:
        sys.path.insert(0, path)
    from smic_codegen import function_set, registry

    return function_set, registry


def road_casadi(run, t, ny: int):
    """u_r, u_r_dot, u_r_ddot as an SX expression of ``t`` (3 ny,), as ``eval_road``."""
    import casadi as ca

    amp = [float(a) for a in run.road_amp]
    on = t >= run.road_t0
    if run.road_kind == _core.RoadKind.STEP:
        v = [ca.if_else(on, a, 0.0) for a in amp]
        return ca.vertcat(*v, *([0.0] * ny), *([0.0] * ny))
    if run.road_kind == _core.RoadKind.SINE:
        w = 2.0 * np.pi * run.road_freq
        ph = w * (t - run.road_t0)
        return ca.vertcat(*[ca.if_else(on, a * ca.sin(ph), 0.0) for a in amp],
                          *[ca.if_else(on, a * w * ca.cos(ph), 0.0) for a in amp],
                          *[ca.if_else(on, -a * w * w * ca.sin(ph), 0.0) for a in amp])
    return ca.DM.zeros(3 * ny)


class CasadiPeer:
    """RK4 step, its ``mapaccum`` over ``nsteps`` steps, and the run function around it.

    ``run_fn(x0, n0, p, pm, pc, pe) -> x(n0 + nsteps)`` is an MX Function: the stage times are
    ``(n0 + k) h`` as in the core (``t = nstep * dt``), the parameters are broadcast to every
    step by CasADi.  :meth:`run_vm` evaluates it in CasADi's virtual machines (MX around SX);
    :meth:`compile` generates C for it, compiles it at ``-O3`` and loads it with
    ``casadi.external``.

    Parameters
    ----------
    run : smic.simulate.RunInputs
    model : smic.Model
    nsteps : int
        Steps per call.
    """

    def __init__(self, run, model, nsteps: int):
        import casadi as ca

        function_set, registry = _codegen()
        fs = function_set.build(registry.get(model.name))
        fns = {g.name: g.fn for g in fs.functions}
        variant = "cl_rhs_nominal" if getattr(run, "nominal", False) and "cl_rhs_nominal" in fns \
            else ("cl_rhs_rigid" if run.plant == _core.PlantVariant.RIGID else "cl_rhs")
        self.variant = variant
        cl = fns[variant]
        installed = {f["name"]: [a["size"] for a in f["inputs"]] for f in model.manifest["functions"]}
        mine = [cl.size1_in(i) * cl.size2_in(i) for i in range(cl.n_in())]
        if installed.get(variant) != mine:
            raise RuntimeError(
                f"the code generator in {ROOT / 'codegen'} builds {variant} with input sizes "
                f"{mine}, the installed smic has {installed.get(variant)}: the source tree and "
                "the installed package differ; reinstall smic from this tree")
        self.run, self.model, self.nsteps = run, model, nsteps
        nx = model.nq + model.nv + 2 * model.m
        self.nx = nx
        x = ca.SX.sym("x", nx)
        t = ca.SX.sym("t")
        p = ca.SX.sym("p", len(run.p))
        pm = ca.SX.sym("pm", len(run.pm))
        pc = ca.SX.sym("pc", len(run.pc))
        pe = ca.SX.sym("pe", len(run.pe))
        hold = ca.DM.zeros(1 + model.nslow)
        h = float(run.dt)

        def f(tt, xx):
            return cl(xx, reference_casadi(run, tt), road_casadi(run, tt, model.ny), p, pm, pc,
                      pe, hold)

        k1 = f(t, x)
        k2 = f(t + 0.5 * h, x + (0.5 * h) * k1)
        k3 = f(t + 0.5 * h, x + (0.5 * h) * k2)
        k4 = f(t + h, x + h * k3)
        xn = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.step = ca.Function("smic_peer_rk4_step", [x, t, p, pm, pc, pe], [xn],
                                ["x", "t", "p", "pm", "pc", "pe"], ["x_next"], {"cse": True})
        self.accum = self.step.mapaccum("smic_peer_rk4_accum", nsteps)
        X0 = ca.MX.sym("x0", nx)
        N0 = ca.MX.sym("n0")
        P, PM = ca.MX.sym("p", len(run.p)), ca.MX.sym("pm", len(run.pm))
        PC, PE = ca.MX.sym("pc", len(run.pc)), ca.MX.sym("pe", len(run.pe))
        times = (N0 + ca.DM(np.arange(nsteps, dtype=float)).T) * h
        xs = self.accum(X0, times, P, PM, PC, PE)
        self.run_fn = ca.Function("smic_peer_rk4_run", [X0, N0, P, PM, PC, PE], [xs[:, -1]],
                                  ["x0", "n0", "p", "pm", "pc", "pe"], ["x_end"])
        self._compiled = None
        self.compile_seconds = None
        self.flags = None

    def x0(self):
        """Initial state with Z_c(0) from the generated ``cl_init`` (as ``smic::reset``)."""
        from .reference import reference, road

        run, m = self.run, self.model
        nqv = m.nq + m.nv
        x = np.concatenate([run.x0, np.zeros(2 * m.m)])
        zc = m.evaluate("cl_init", x, reference(run, 0.0), road(run, 0.0, m.ny), run.p, run.pm,
                        run.pc, run.pe, np.zeros(1 + m.nslow))[0][:, 0]
        x[nqv:nqv + m.m] = zc
        return x

    def _call(self, fn, x0, n0):
        r = self.run
        return np.array(fn(x0, float(n0), r.p, r.pm, r.pc, r.pe)).ravel()

    def run_vm(self, x0, n0: int = 0) -> np.ndarray:
        """State after ``nsteps`` steps from ``x0`` at step ``n0``, in CasADi's VMs."""
        return self._call(self.run_fn, x0, n0)

    def compile(self, workdir=None, flags=FLAG_SETS[0]) -> None:
        """Generate C for the run function, compile it to a shared library with ``flags`` and
        load it (the current compiled function; one library per flag set, so each loads anew)."""
        import time

        import casadi as ca

        wd = Path(workdir or tempfile.mkdtemp(prefix="smic_bench_casadi_"))
        wd.mkdir(parents=True, exist_ok=True)
        name = self.run_fn.name()
        t0 = time.perf_counter()
        cg = ca.CodeGenerator(name + ".c", {"with_header": False})
        cg.add(self.run_fn)
        cg.generate(str(wd) + os.sep)
        tag = "".join(c if c.isalnum() else "_" for c in "".join(flags))
        so = wd / f"{name}{tag}.so"
        cc = os.environ.get("CC", "cc")
        subprocess.run([cc, *flags, "-fPIC", "-shared", "-o", str(so), str(wd / (name + ".c")),
                        "-lm"], check=True)
        self.compile_seconds = time.perf_counter() - t0
        self._compiled = ca.external(name, str(so))
        self.flags = list(flags)

    def run_compiled(self, x0, n0: int = 0) -> np.ndarray:
        """State after ``nsteps`` steps from ``x0`` at step ``n0``, compiled C."""
        if self._compiled is None:
            self.compile()
        return self._call(self._compiled, x0, n0)

    def simulate(self, total_steps: int, compiled: bool = True) -> np.ndarray:
        """Final state after ``total_steps`` (a multiple of ``nsteps``) from the initial state."""
        if total_steps % self.nsteps:
            raise ValueError(f"total_steps = {total_steps} is not a multiple of {self.nsteps}")
        x = self.x0()
        for c in range(total_steps // self.nsteps):
            x = (self.run_compiled if compiled else self.run_vm)(x, c * self.nsteps)
        return x
