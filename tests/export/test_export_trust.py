"""The exported C holds nothing but what smic generated, builds strictly and refuses bad calls.

* a config name that closes the banner comment (``*/ __asm__(...) /*``) stays comment text: no
  object file of the export has an ``.init_array`` entry or the injected assembly;
* a parameter doc / unit with a trigraph (``??/``), control characters and ``*/`` builds under
  ``-std=c99 -pedantic -Wall -Wextra -Werror`` and reads back from the library unchanged;
* the whole export, CasADi's law and plant included, builds with exactly those flags (gcc) and
  its harness still equals ``smic.simulate`` bit for bit, as it does after ``make CFLAGS=-O3``
  (the Makefile's required flags survive a user's CFLAGS);
* every entry point returns ``ERR_ARGUMENT`` for a NULL pointer, and ``step`` refuses a state
  beyond the config's ``sim.state_bound`` (``q = 1e300``) with ``ERR_BOUND``, writing nothing.

Cost: one model-1 export with harness (about 10 s) and a few compiles of it.
"""

from __future__ import annotations

import copy
import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import smic
import smic_codegen.export as cg_export
from smic.compile import C_FLAGS
from smic.export import read_harness

STRICT = "-std=c99 -pedantic -Wall -Wextra -Werror"
# valid C after the old banner's "/* ... config '": an .init_array entry (a constructor at 0)
INJECTED = 'x */ __asm__(".pushsection .init_array; .quad 0; .popsection"); /*'
NASTY = "m??/ \x01\x1b tab\there */ /* \\"  # a trigraph, control characters, delimiters


def _config(extra=None):
    return smic.scenario("model1-wall").replace({"sim.control_period": 1e-3, **(extra or {})})


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    """model 1's export with harness, from a config named to break out of the banner."""
    tmp = tmp_path_factory.mktemp("trust")
    cfg = _config({"name": INJECTED})
    exp = smic.export_controller(cfg, tmp / "written", harness=True)
    return cfg, exp, smic.simulate(cfg)


def _copy(exp, dest: Path) -> Path:
    shutil.copytree(exp.directory, dest)
    return dest


def _make(folder: Path, *args):
    return subprocess.run(["make", "-s", "-C", str(folder), *args], capture_output=True,
                          text=True)


def _harness_matches(cfg, r, folder: Path, tmp: Path):
    out = tmp / "run.bin"
    subprocess.run([str(folder / "harness" / "harness"), str(out)], check=True)
    model = smic.get_model(cfg.model)
    t, x, _ = read_harness(out, model)
    nx = model.manifest["dims"]["nx"]
    np.testing.assert_array_equal(_bits(t), _bits(r.time))
    np.testing.assert_array_equal(_bits(x), _bits(r.data[:, :nx]))


def test_injected_banner_stays_a_comment(export, tmp_path):
    _, exp, _ = export
    folder = _copy(exp, tmp_path / "c")
    build = _make(folder)  # the export's own Makefile and flags (-std=c99)
    assert build.returncode == 0, build.stderr
    objects = list(folder.glob("*.o"))
    for src in folder.glob("harness/*.c"):  # the harness's units as objects too
        objects.append(src.with_suffix(".o"))
        subprocess.run(["gcc", "-std=c99", "-pedantic", "-I", str(folder), "-c", str(src), "-o",
                        str(objects[-1])], check=True)
    assert len(objects) == 4
    for src in [*folder.glob("*.[ch]"), *folder.glob("harness/*.[ch]")]:
        assert "__asm__" in src.read_text().splitlines()[0], src  # the name is in the banner
        # ... and only in comments: the C preprocessor's view without them has none of it
        code = subprocess.run(["gcc", "-std=c99", "-fpreprocessed", "-dD", "-E", "-P", str(src)],
                              capture_output=True, text=True, check=True).stdout
        assert "__asm__" not in code and "pushsection" not in code, src
    for obj in objects:  # a constructor would be an .init_array entry; nor is the asm there
        sections = subprocess.run(["readelf", "-SW", str(obj)], capture_output=True, text=True,
                                  check=True).stdout
        assert ".init_array" not in sections and b"pushsection" not in obj.read_bytes(), obj
    for name in ("Makefile", "CMakeLists.txt"):  # one comment line there, no rule or command
        assert [line for line in (folder / name).read_text().splitlines()
                if "__asm__" in line] == [(folder / name).read_text().splitlines()[0]]


def test_strict_build_and_plain_cflags_keep_the_bits(export, tmp_path):
    cfg, exp, r = export
    # the Makefile's comment names the flags it uses
    makefile = (exp.directory / "Makefile").read_text()
    assert f"generated C by default ({' '.join(C_FLAGS)}, never" in makefile
    assert f"CFLAGS ?= {' '.join(C_FLAGS)}\n" in makefile
    for i, cflags in enumerate([f"-O3 -fno-math-errno {STRICT}", "-O3",
                                "-O3 -march=native"]):
        folder = _copy(exp, tmp_path / f"b{i}")
        build = _make(folder, "CC=gcc", f"CFLAGS={cflags}", "harness")
        assert build.returncode == 0, (cflags, build.stderr)
        _harness_matches(cfg, r, folder, tmp_path)


def test_docs_and_units_are_literals_that_read_back(monkeypatch, tmp_path):
    original = cg_export.write_export

    def nasty(d, manifest, out, **kw):
        manifest = copy.deepcopy(manifest)
        for e in manifest["layouts"]["pc"]["entries"]:
            e["doc"], e["unit"] = NASTY + e["name"], NASTY
        return original(d, manifest, out, **kw)

    monkeypatch.setattr(cg_export, "write_export", nasty)
    exp = smic.export_controller(_config(), tmp_path / "c")
    build = _make(exp.directory, f"CFLAGS=-O2 {STRICT}")
    assert build.returncode == 0, build.stderr
    lib = ctypes.CDLL(str(exp.directory / f"lib{exp.prefix}.so"))

    class Entry(ctypes.Structure):
        _fields_ = [("name", ctypes.c_char_p), ("offset", ctypes.c_int), ("rows", ctypes.c_int),
                    ("cols", ctypes.c_int), ("unit", ctypes.c_char_p), ("doc", ctypes.c_char_p)]

    entries = smic.get_model("model1").layouts["pc"]["entries"]
    n = len(smic.get_model("model1").layouts["p"]["entries"]) + len(entries)
    table = (Entry * n).in_dll(lib, f"{exp.prefix}_param_layout")
    pc = [t for t in table if t.name.startswith(b"pc.")]
    assert [t.doc for t in pc] == [(NASTY + e["name"]).encode() for e in entries]
    assert {t.unit for t in pc} == {NASTY.encode()}


def test_a_doc_longer_than_c99_allows_is_refused(monkeypatch, tmp_path):
    original = cg_export.write_export

    def long_doc(d, manifest, out, **kw):
        manifest = copy.deepcopy(manifest)
        manifest["layouts"]["pc"]["entries"][0]["doc"] = "x" * 5000
        return original(d, manifest, out, **kw)

    monkeypatch.setattr(cg_export, "write_export", long_doc)
    first = smic.get_model("model1").layouts["pc"]["entries"][0]["name"]
    with pytest.raises(smic.ConfigError, match=rf"model model1: pc\.{first}\.doc = 'xxx.*: "
                                               r"5000 bytes in UTF-8; .* at most 4095"):
        smic.export_controller(_config(), tmp_path / "c")


NULL_CHECK = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "PREFIX.h"
static PREFIX_state s;
int main(void) {
  double v[64] = {0}, u[8] = {7, 7, 7, 7, 7, 7, 7, 7}, q[UPPER_NQ] = {0}, qd[UPPER_NV] = {0};
  double f[UPPER_DIM_EE] = {0};
  int status;
  if (PREFIX_init(&s, NULL) != UPPER_OK) return 10;
  printf("%d %d %d %d %d %d %d %d %d\n", PREFIX_init(NULL, NULL),
         PREFIX_set_reference(NULL, v, v, v, v), PREFIX_set_reference(&s, v, NULL, v, v),
         PREFIX_set_road(NULL, v), PREFIX_set_road(&s, NULL),
         PREFIX_config_reference(0.0, NULL), PREFIX_config_road(0.0, NULL),
         PREFIX_step(0.0, NULL, qd, f, &s, u), PREFIX_start(0.0, q, qd, NULL, &s));
  q[0] = 1e300;                                      /* finite, far beyond the state bound */
  status = PREFIX_step(0.0, q, qd, f, &s, u);
  printf("%d %d %g\n", status, s.fail_index, u[0]);
  q[0] = 0.0, qd[UPPER_NV - 1] = -2.0 * s.state_bound;
  status = PREFIX_step(0.0, q, qd, f, &s, u);
  printf("%d %d %g\n", status, s.fail_index, u[0]);
  qd[UPPER_NV - 1] = 0.0, q[0] = 0.1;
  status = PREFIX_step(0.0, q, qd, f, &s, u);
  printf("%d %lld\n", status, s.steps);
  return 0;
}
"""


def test_null_arguments_and_the_state_bound(export, tmp_path):
    cfg, exp, _ = export
    folder = _copy(exp, tmp_path / "c")
    assert _make(folder).returncode == 0
    main = folder / "check.c"
    main.write_text(NULL_CHECK.replace("PREFIX", exp.prefix)
                    .replace("UPPER", exp.prefix.upper()))
    subprocess.run(["gcc", *STRICT.split(), "-I", str(folder), str(main),
                    str(folder / f"lib{exp.prefix}.a"), "-lm", "-o", str(folder / "check")],
                   check=True)
    lines = subprocess.run([str(folder / "check")], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    assert lines[0].split() == ["1"] * 9                     # ERR_ARGUMENT everywhere
    nq = smic.get_model(cfg.model).nq
    assert lines[1].split() == ["4", "0", "7"]               # ERR_BOUND at q[0], u untouched
    nv = smic.get_model(cfg.model).manifest["dims"]["nv"]
    assert lines[2].split() == ["4", str(nq + nv - 1), "7"]  # ... at the last qd
    assert lines[3].split() == ["0", "1"]                    # within the bound: a step
    header = (folder / f"{exp.prefix}.h").read_text()
    assert f"#define {exp.prefix.upper()}_STATE_BOUND {cfg.sim.state_bound!r}" in header
