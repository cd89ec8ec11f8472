"""Model ABI v2 at load time: tiny fake entry libraries built here with the system C compiler.

Each library is a complete, valid smic model entry (dummy functions with the sizes the core
expects) with ONE defect switched on by a macro, so each test shows that exactly that defect
is what the loader rejects (the defect-free build loads).  A rejected library must also be
closed again (no handle left mapped in the process).  Every load runs in a fresh Python
process: a loaded model stays registered for the life of a process, and these fakes must not
show up in the other tests' ``smic.list_models()``.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from smic import _core

ABI_DIR = Path(__file__).resolve().parents[1] / "codegen" / "smic_codegen" / "abi"

# nq = nv = 2, ny = 1, m = 1 -> nx = 6, nslow = 1; np = 3, npc = 2, npe = 1, naux = 3 (u first)
FAKE_C = r"""
#include "smic_model_abi.h"
static int eval_ok(const double** a, double** r, int* iw, double* w, int mem) {
  (void)a; (void)r; (void)iw; (void)w; (void)mem; return 0;
}
static int eval_init(const double** a, double** r, int* iw, double* w, int mem) {
  (void)a; (void)iw; (void)w; (void)mem; r[0][0] = 0.0;
#ifdef INIT_FAILS
  return 1;
#else
  return 0;
#endif
}
__attribute__((unused)) static int eval_twin(const double** a, double** r, int* iw, double* w,
                                            int mem) {
  (void)a; (void)r; (void)iw; (void)w; (void)mem; return 0;
}
static int work(int* a, int* r, int* iw, int* w) { *a = 8; *r = 2; *iw = 0; *w = 0; return 0; }
#ifdef BAD_FUNCTION_SIZE
static const int cl_in[] = {7, 4, 3, 3, 3, 2, 1, 2};  /* x has 7 values, the core needs nx = 6 */
#else
static const int cl_in[] = {6, 4, 3, 3, 3, 2, 1, 2};
#endif
static const int cl_in_aux[] = {6, 4, 3, 3, 3, 2, 1, 2};
#ifdef TIER_SHAPE
static const int cl_in_tier[] = {6, 4, 3, 3, 3, 2, 1, 3};
#endif
static const int rows1[] = {6}, rows2[] = {6, 3}, rows_init[] = {1}, cols[] = {1, 1};
static const int qdot_in[] = {2, 2, 3}, qdot_rows[] = {2};
static const smic_function_entry functions[] = {
  {"cl_rhs", &eval_ok, &work, 8, 1, cl_in, rows1, cols},
  {"cl_rhs_rigid", &eval_ok, &work, 8, 1, cl_in_aux, rows1, cols},
  {"cl_rhs_nominal", &eval_ok, &work, 8, 1, cl_in_aux, rows1, cols},
  {"cl_rhs_aux", &eval_ok, &work, 8, 2, cl_in_aux, rows2, cols},
  {"cl_rhs_rigid_aux", &eval_ok, &work, 8, 2, cl_in_aux, rows2, cols},
  {"cl_rhs_nominal_aux", &eval_ok, &work, 8, 2, cl_in_aux, rows2, cols},
  {"cl_init", &eval_init, &work, 8, 1, cl_in_aux, rows_init, cols},
  {"qdot", &eval_ok, &work, 3, 1, qdot_in, qdot_rows, cols},
#ifdef TIER_TWIN  /* an instruction-set twin (smic_codegen.sources ISA_TIERS) */
  {"cl_rhs@x86-64-v3", &eval_twin, &work, 8, 1, cl_in_aux, rows1, cols},
#endif
#ifdef TIER_UNKNOWN
  {"cl_rhs@x86-64-v9", &eval_twin, &work, 8, 1, cl_in_aux, rows1, cols},
#endif
#ifdef TIER_SHAPE  /* a twin whose last input (hold) has 3 values, not 2 */
  {"cl_rhs@x86-64-v3", &eval_twin, &work, 8, 1, cl_in_tier, rows1, cols},
#endif
};
#ifndef STRUCT_SIZE_DELTA
#define STRUCT_SIZE_DELTA 0
#endif
static const smic_model_entry entry = {
  .abi_version = SMIC_MODEL_ABI_VERSION,
  .struct_size = (int)sizeof(smic_model_entry) + STRUCT_SIZE_DELTA,
  .function_entry_size = (int)sizeof(smic_function_entry),
  .generator_version = "test",
  .name = MODEL_NAME,
  .functions = functions,
  .n_functions = sizeof(functions) / sizeof(functions[0]),
  .manifest = "{\"content_hash\": \"" MODEL_NAME "\"}",
  .nq = 2, .nv = 2, .ny = 1, .m = 1, .dim_ee = 1, .velocity_is_qdot = 1,
  .aux_u = 0, .aux_contact = -1, .aux_sigma_min = -1, .pc_k_m = -1,
};
#ifdef OLD_ABI  /* what an ABI v1 library exports: the v1 entry point only */
__attribute__((visibility("default"))) const smic_model_entry* smic_model_entry_v1(void) {
  return &entry;
}
#else
__attribute__((visibility("default"))) const smic_model_entry* SMIC_MODEL_ENTRY_FN(void) {
  return &entry;
}
#endif
"""


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler (cc) to build the fake model libraries")
    out = tmp_path_factory.mktemp("fake-abi")
    src = out / "fake.c"
    src.write_text(FAKE_C)

    def make(name: str, *defines: str) -> str:
        lib = out / f"lib{name}.so"
        cmd = [cc, "-shared", "-fPIC", "-Wall", "-Wextra", "-Werror", f"-I{ABI_DIR}",
               f'-DMODEL_NAME="{name}"', *[f"-D{d}" for d in defines], str(src), "-o", str(lib)]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        return str(lib)

    return make


# Runs in a fresh process: load the library, then run 10 steps of dummy options on it; prints
# JSON {"error", "mapped" (the library still mapped afterwards), "models", run results}.
_LOAD = r"""
import json, sys
import numpy as np
from smic import _core
lib = sys.argv[1]
out = {"error": None}
try:
    model = _core.load_model_library(lib)
    out.update(name=model.name, nx=model.nx, naux=model.naux, np=model.np, npc=model.npc,
               isa=model.isa)
    options = _core.RunOptions(p=np.zeros(3), pm=np.zeros(3), pc=np.zeros(2), pe=np.zeros(1),
                               ref_x0=np.zeros(1), ref_v0=np.zeros(1), F_d=np.zeros(1),
                               road_amp=np.zeros(1), u_fixed=np.zeros(1), x0=np.zeros(4),
                               dt=1e-3, nsteps=10)
    r = _core.simulate(model, options)
    out.update(status=r["status"].name, status_name=r["status_name"],
               fail_step=r["fail_step"], nstep=r["nstep"], rows=len(r["time"]))
except RuntimeError as exc:
    out["error"] = str(exc)
out["mapped"] = lib in open("/proc/self/maps").read()
out["models"] = _core.list_models()
print(json.dumps(out))
"""


def load(lib: str) -> dict:
    """Load ``lib`` in a fresh process (see _LOAD); its report."""
    p = subprocess.run([sys.executable, "-c", _LOAD, lib], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout)


def test_a_valid_entry_loads_and_runs(build):
    r = load(build("fake_abi_ok"))
    assert r["error"] is None and r["mapped"] and "fake_abi_ok" in r["models"]
    assert (r["name"], r["nx"], r["naux"], r["np"], r["npc"]) == ("fake_abi_ok", 6, 3, 3, 2)
    # dummy dynamics (xdot = 0): all 10 steps and 11 samples
    assert (r["status"], r["nstep"], r["rows"]) == ("OK", 10, 11)


def test_an_instruction_set_twin_is_called_where_the_cpu_has_it(build):
    """A "<f>@<tier>" entry: the core runs it where the CPU and SMIC_ISA allow the tier."""
    r = load(build("fake_abi_twin", "TIER_TWIN"))
    assert r["error"] is None and r["status"] == "OK"
    assert r["isa"] == ("x86-64-v3" if _core.isa_tier() != "baseline" else "baseline")


@pytest.mark.parametrize("name, defines, message", [
    ("fake_abi_struct", ("STRUCT_SIZE_DELTA=8",),
     r"model fake_abi_struct: entry struct sizes \d+ / \d+ bytes, this core's are \d+ / \d+"),
    ("fake_abi_fn", ("BAD_FUNCTION_SIZE",),
     r"model fake_abi_fn: cl_rhs has n_in 8 \[7, 4, 3, 3, 3, 2, 1, 2\], n_out 1 rows \[6\] "
     r"cols \[1\]; the core expects n_in 8 \[6, 4, 3, 3, 3, 2, 1, 2\]"),
    ("fake_abi_tier_name", ("TIER_UNKNOWN",),
     r"model fake_abi_tier_name: function table entry cl_rhs@x86-64-v9 names no function and "
     r"tier \(x86-64-v3, x86-64-v4\) of this core"),
    ("fake_abi_tier_shape", ("TIER_SHAPE",),
     r"model fake_abi_tier_shape: cl_rhs@x86-64-v3: not the inputs and outputs of cl_rhs"),
    ("fake_abi_old", ("OLD_ABI",),
     r"was built for model ABI v1 \(it exports smic_model_entry_v1\); this smic reads ABI v2: "
     r"rebuild it with smic.compile_model\(\.\.\., force=True\)"),
])
def test_a_bad_entry_is_rejected_and_closed(build, name, defines, message):
    r = load(build(name, *defines))
    assert r["error"] is not None and re.search(message, r["error"]), r["error"]
    assert not r["mapped"], "the rejected library is still mapped: its handle leaked"
    assert name not in r["models"]


def test_a_failing_cl_init_is_a_status(build):
    r = load(build("fake_abi_init", "INIT_FAILS"))
    assert r["error"] is None
    assert r["status"] == "INIT_ERROR" == _core.Status.INIT_ERROR.name
    assert r["status_name"] == "initial compensator state error" == _core.status_text(
        _core.Status.INIT_ERROR)
    assert (r["fail_step"], r["nstep"], r["rows"]) == (0, 0, 0)  # no step, nothing recorded


# --------------------------------------------------------------------------- entry offsets


@pytest.mark.parametrize("name", _core.list_models())
def test_entry_offsets_are_the_role_channels(name):
    """The offsets the generator wrote into the entry (the core reads no manifest for them) are
    where the manifest's roles put the input, contact force and sigma_min channels and k_m."""
    import smic

    model, core = smic.get_model(name), _core.get_model(name)
    nx = core.nx
    actuated = [r["coordinate"] for r in model.roles["actuated"]]
    want_u = [model.channels.index(model.channel("input", c)) - nx for c in actuated]
    assert want_u == list(range(core.aux_u, core.aux_u + core.nslow))
    assert core.aux_contact == model.channels.index(model.channel("contact_force")) - nx
    assert core.aux_sigma_min == model.channels.index(model.channel("sigma_min")) - nx
    k_m = next(e for e in model.layouts["pc"]["entries"] if e["name"] == "k_m")
    assert core.pc_k_m == k_m["offset"]


def test_entry_offsets_reject_scattered_inputs():
    """The zero-order hold reads the inputs as one block: a manifest whose input channels are
    not contiguous (here two swapped) cannot be emitted."""
    import copy

    import smic
    from smic_codegen.emit import entry_offsets

    manifest = smic.get_model("model1").manifest
    assert entry_offsets(manifest)["aux_u"] == _core.get_model("model1").aux_u
    bad = copy.deepcopy(manifest)
    aux = bad["channels"]["aux"]
    u = aux.index(next(iter(bad["roles"]["channels"]["input"].values())))
    aux[u], aux[u + 1] = aux[u + 1], aux[u]
    with pytest.raises(ValueError, match="input channels .* are not contiguous in this order"):
        entry_offsets(bad)
