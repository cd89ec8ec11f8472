"""Write the generated C, headers, manifests and the C++ registry table.

Per model ``<name>`` under ``OUT/<name>/``:

* ``smic_<name>_cl_<group>.c/.h`` and ``smic_<name>_cl_<group>_rec.c/.h`` per variant group the
  library holds: the fused closed-loop stage functions (the simulation hot path) and their
  record-rate ``*_aux`` twins,
* ``smic_<name>_terms1.c/.h`` ... the model terms and ``cl_init`` (Python model API, tests),
* ``smic_<name>_entry.c`` the function table and manifest text (the model ABI),
* ``manifest.json``          dims, names, units, defaults, layouts, functions, versions, hash.

(the units and their flags: :mod:`smic_codegen.sources`), and ``OUT/registry_table.inc``, the
C++ table of every model's entry that ``cpp/src/registry.cpp`` includes.  Many small files let
the units compile in parallel, and a function's file does not depend on what else is built.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from . import __version__
from .channels import roles
from .cstrings import c_comment, c_identifier, c_string_literal
from .function_set import FunctionSet, build
from .lanes import WIDTHS, lane_c, lane_name, lane_symbol
from .registry import MODELS, get
from .sources import (TERMS_PARTS, VARIANT_GROUPS, check_groups, isa_suffix, lanes_stem,
                      model_units, stem, unit_name, units)
from .variants import SPECIALISATIONS
from .vmath import use_in_scalar_c

#: pinned code-generation options (acados convention); written to the manifest
CODEGEN_OPTIONS = {"casadi_int": "int", "casadi_real": "double", "with_header": True,
                   "mex": False}


def _renamed(prefix: str, fn: ca.Function) -> ca.Function:
    sx_in = fn.sx_in()
    # dense outputs: the C++ side reads every output as a full column-major array
    outs = [ca.densify(o) for o in fn.call(sx_in)]
    return ca.Function(prefix + fn.name(), sx_in, outs, fn.name_in(), fn.name_out(),
                       {"cse": True})


def _write_if_changed(path: Path, text: str) -> None:
    """Keep mtimes of unchanged outputs so the build does not recompile them."""
    if path.exists() and path.read_text() == text:
        return
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


#: CasADi's per-file helpers (``casadi_real casadi_sq(casadi_real x) { ... }``): global symbols,
#: which GCC may not inline in position-independent code (semantic interposition), i.e. in
#: ``_core`` and every user-model library, where they were 1,100 of a model-1 step's 6,300
#: instructions (callgrind inside the Python module).  Made ``static``, they inline everywhere.
_HELPER_DEF = re.compile(r"^casadi_real (casadi_\w+)\(", re.M)


def _static_helpers(c_text: str) -> str:
    """The generated C with CasADi's helpers static; the same values."""
    return _HELPER_DEF.sub(r"static casadi_real \1(", c_text)


_NULL_IN = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0;")
_NULL_OUT = re.compile(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)")


def _dense_io(c_text: str) -> str:
    """CasADi's C reads a NULL input as zeros and skips a NULL output: one test and branch per
    input element and output element (a fifth of model 1's stage function).  The closed-loop
    functions are always called with every pointer set (``cpp/src/step.cpp``, ``Model.evaluate``),
    so the hot files read and write them directly (codegen/CONVENTIONS.md)."""
    return _NULL_OUT.sub(r"\2", _NULL_IN.sub(r"arg[\1][\2];", c_text))


def isa_symbol(symbol: str, tier: str) -> str:
    """The symbol of ``symbol``'s twin for instruction-set tier ``tier``."""
    return f"{symbol}_isa_{isa_suffix(tier)}"


def _isa_twin(text: str, prefix: str, tier: str) -> str:
    """A stage unit's C or header for ``tier``: the same text with every symbol of the model
    (``prefix`` = ``smic_<name>_``) renamed by :func:`isa_symbol`, so that the unit and its
    twins link into one library.  The unit is self-contained (only system headers), and the
    renaming is the same in every occurrence, so the code is the same."""
    pat = re.compile(r"\b(" + re.escape(prefix) + r"\w+)")
    return pat.sub(lambda m: isa_symbol(m.group(1), tier), text)


#: CasADi's division statement (its operands are always work variables; constants too)
_DIV = re.compile(r"=\((a\d+)/(a\d+)\);")
#: a division left in code (not a comment or a string) after :func:`_reciprocal_divisions`
_LEFT_DIV = re.compile(r"(?<!1\.)/\s*(?:a\d|\()")


def _reciprocal_divisions(c_text: str) -> str:
    """Every division ``x / d`` of CasADi's C as ``x * (1. / d)``: GCC computes the reciprocal
    of a denominator once for all its quotients (CSE; without -freciprocal-math it may not do
    this itself), and a reciprocal of a parameter-only denominator (a mass sum, a gain) leaves
    the critical path.  Most of a stage function's divisions share a denominator, and a vector
    division costs several times a scalar one per lane.  The lane forms emit the same
    operation (``lanes._BINARY``), so they keep equal to
    the scalar code bit for bit; ``x * (1 / d)`` may differ from ``x / d`` in the last bit.

    Raises
    ------
    ValueError
        If a division is left that CasADi wrote differently (the lanes would no longer equal
        the scalar code).
    """
    out = _DIV.sub(r"=(\1*(1./\2));", c_text)
    code = re.sub(r'/\*.*?\*/|"(?:\\.|[^"\\])*"', "", out, flags=re.S)
    left = _LEFT_DIV.search(code)
    if left:
        raise ValueError("CasADi's C has a division smic_codegen.emit._reciprocal_divisions "
                         f"does not rewrite: {code[max(0, left.start() - 40):left.end() + 20]!r}")
    return out


def rewrite_scalar_c(c_text: str) -> str:
    """CasADi's generated C as smic compiles it (every rewrite value-preserving up to the last
    bit of a quotient): ``sin``, ``cos``, ``fmin``, ``fmax`` of smic_codegen.vmath (the lane
    forms' operations), CasADi's helpers static, divisions by reciprocals."""
    return _reciprocal_divisions(_static_helpers(use_in_scalar_c(c_text)))


def _generate_c(directory: Path, stem: str, fns, dense_io: bool = False) -> tuple[str, str]:
    cg = ca.CodeGenerator(stem + ".c", dict(CODEGEN_OPTIONS))
    for f in fns:
        cg.add(f)
    tmpdir = directory / ".tmp_cg"
    tmpdir.mkdir(exist_ok=True)
    cg.generate(str(tmpdir) + os.sep)
    c_text = rewrite_scalar_c((tmpdir / (stem + ".c")).read_text())
    if dense_io:
        c_text = _dense_io(c_text)
    h_text = (tmpdir / (stem + ".h")).read_text()
    for f in tmpdir.iterdir():
        f.unlink()
    tmpdir.rmdir()
    return c_text, h_text


def manifest_of(fs: FunctionSet, groups=VARIANT_GROUPS) -> dict:
    """The manifest of the library that holds the variant groups ``groups`` (its functions: the
    group-less ones and those of ``groups``; ``variants`` says which groups exist and which are
    built)."""
    d = fs.desc
    funcs = []
    for g in held(fs, groups):
        f = g.fn
        funcs.append({
            "name": g.name,
            "symbol": f"smic_{d.name}_{g.name}",
            "doc": g.doc,
            "hot": g.hot,
            "inputs": [{"name": f.name_in(i), "size": f.size1_in(i) * f.size2_in(i)}
                       for i in range(f.n_in())],
            "outputs": [{"name": f.name_out(i), "rows": f.size1_out(i), "cols": f.size2_out(i)}
                        for i in range(f.n_out())],
        })
    nx = len(fs.state_names)
    return {
        "name": d.name,
        "doc": d.doc,
        "dims": {"nq": d.nq, "nv": d.nv, "velocity_is_qdot": d.velocity_is_qdot, "ny": d.ny, "nslow": d.nslow, "nu": d.nslow, "m": d.m,
                 "nx": nx, "naux": len(fs.aux_names), "dim_ee": d.dim_ee},
        "coordinates": [{"name": c.name, "unit": c.unit, "doc": c.doc,
                         "flexible": i < d.ny} for i, c in enumerate(d.coordinates)],
        "velocities": list(d.velocities),
        "task": {"rows": list(d.task_rows), "units": list(d.task_units),
                 "force_map": [list(r) for r in d.force_map]},
        "ee_axes": list(d.ee_axes),
        "layouts": {k: v.to_json() for k, v in fs.layouts.items()},
        "inputs": {
            "ref": "[x_d (m), x_d_dot (m), x_d_ddot (m), F_d (m)]",
            "road": "[u_r (ny), u_r_dot (ny), u_r_ddot (ny)]",
            "hold": "[w_hold, u_hold (nu)]: applied torque = (1-w) tau_controller + w u_hold",
        },
        "channels": {"state": fs.state_names, "state_units": fs.state_units,
                     "aux": fs.aux_names, "aux_units": fs.aux_units},
        # the one place the library reads a model's roles (and role -> channel names) from
        "roles": roles(d),
        "functions": funcs,
        # the variant groups (smic_codegen.sources): each one's functions, and which are here;
        # smic.compile builds a missing group on first use
        "variants": {"groups": {grp: [g.name for g in fs.functions if g.group == grp]
                                for grp in VARIANT_GROUPS
                                if any(g.group == grp for g in fs.functions)},
                     "built": list(check_groups(groups))},
        # build-time specialisations of the stage functions (variants.py): each a group of
        # functions, its parent and the pc entries whose values select it
        "specialisations": [sp.to_json(fs.layouts["pc"]) for sp in SPECIALISATIONS],
        "versions": {"casadi": ca.__version__, "smic_codegen": __version__},
        # the plain-data description the model was generated from (smic.Model.spec)
        **({"spec": d.spec.flattened().to_dict()} if getattr(d, "spec", None) is not None else {}),
        "codegen_options": CODEGEN_OPTIONS,
    }


def held(fs: FunctionSet, groups) -> list:
    """The functions of ``fs`` a library holding the variant groups ``groups`` has, in order."""
    return [g for g in fs.functions if g.group is None or g.group in groups]


def lanes_manifest(fs: FunctionSet, widths, groups=VARIANT_GROUPS) -> dict:
    """The manifest's ``lanes``: the lane forms (W runs per call, inputs and outputs
    ``[k * W + l]``) of the stage functions, in the C function table, not in "functions" (they
    take W-fold inputs).  ``widths`` empty: none were generated."""
    return {"widths": list(widths), "functions": [g.name for g in held(fs, groups) if g.lanes]}


ABI_DIR = Path(__file__).resolve().parent / "abi"
ABI_HEADER = "smic_model_abi.h"


def abi_version() -> int:
    """``SMIC_MODEL_ABI_VERSION`` of the header the entry files are compiled against."""
    for line in (ABI_DIR / ABI_HEADER).read_text().splitlines():
        if line.startswith("#define SMIC_MODEL_ABI_VERSION"):
            return int(line.split()[2])
    raise RuntimeError(f"{ABI_DIR / ABI_HEADER}: no SMIC_MODEL_ABI_VERSION")


def entry_offsets(manifest: dict) -> dict:
    """The offsets of the model entry the core reads (ABI v2), found by role in the manifest's
    ``roles`` section and the ``pc`` layout (no channel name is spelled here); -1 where the model
    has none.

    Returns
    -------
    dict
        ``aux_u`` (aux index of the first of the ``nu`` input channels, role ``input``),
        ``aux_contact`` (role ``contact_force``), ``aux_sigma_min`` (role ``sigma_min``),
        ``pc_k_m`` (offset of ``k_m`` in ``pc``), in the order of the entry struct.

    Raises
    ------
    ValueError
        If the input channels are not ``nu`` contiguous aux channels (the zero-order hold reads
        them as one block).
    """
    aux = manifest["channels"]["aux"]
    by_role = manifest["roles"]["channels"]

    def index(role: str) -> int:
        name = by_role.get(role)
        return aux.index(name) if isinstance(name, str) and name in aux else -1

    inputs = list(by_role.get("input", {}).values())
    u = aux.index(inputs[0]) if inputs and inputs[0] in aux else -1
    nu = manifest["dims"]["nu"]
    if u >= 0 and aux[u:u + nu] != inputs:
        raise ValueError(f"aux channels {aux}: the {nu} input channels {inputs} are not "
                         "contiguous in this order")
    pc = {e["name"]: e["offset"] for e in manifest["layouts"]["pc"]["entries"]}
    return {"aux_u": u, "aux_contact": index("contact_force"),
            "aux_sigma_min": index("sigma_min"), "pc_k_m": pc.get("k_m", -1)}


def entry_c(name: str, manifest: dict, banner: str, stems, isa_rows=()) -> str:
    """The model's entry file: its function table and manifest as a ``smic_model_entry``.

    Built-ins are linked statically and found through ``smic_<name>_model_entry``; a runtime
    model is compiled with ``-DSMIC_MODEL_SHARED`` into a shared library that also exports the
    version-tagged ``smic_model_entry_v<ABI>`` the core looks up with ``dlsym``.  ``stems``:
    the model's other C files (their headers are included).  ``isa_rows``: ``(function, tier,
    symbol)`` of the stage functions' instruction-set tiers, listed as ``<function>@<tier>``
    (smic_codegen.sources, "Instruction-set tiers"); ``symbol`` is the twin's, or the function's
    own when the stage unit itself was compiled for the tier.
    """
    lines = [banner.rstrip("\n"), f'#include "{ABI_HEADER}"',
             *[f'#include "{st}.h"' for st in stems],
             *([f'#include "{lanes_stem(name)}.h"'] if manifest["lanes"]["widths"] else []), ""]
    rows = []
    for f in manifest["functions"]:
        sym = f["symbol"]
        ins = ", ".join(str(i["size"]) for i in f["inputs"])
        orows = ", ".join(str(o["rows"]) for o in f["outputs"])
        ocols = ", ".join(str(o["cols"]) for o in f["outputs"])
        lines.append(f"static const int {sym}_in_sizes[] = {{{ins}}};")
        lines.append(f"static const int {sym}_out_rows[] = {{{orows}}};")
        lines.append(f"static const int {sym}_out_cols[] = {{{ocols}}};")
        rows.append(f'  {{{c_string_literal(f["name"])}, &{sym}, &{sym}_work, '
                    f'{len(f["inputs"])}, {len(f["outputs"])}, {sym}_in_sizes, {sym}_out_rows, '
                    f'{sym}_out_cols}},')
    # the lane forms: same inputs and outputs, each W times as long (lane-interleaved)
    by_name = {f["name"]: f for f in manifest["functions"]}
    for width in manifest["lanes"]["widths"]:
        for fname in manifest["lanes"]["functions"]:
            f = by_name[fname]
            sym = lane_symbol(f["symbol"], width)
            ins = ", ".join(str(width * i["size"]) for i in f["inputs"])
            orows = ", ".join(str(width * o["rows"]) for o in f["outputs"])
            ocols = ", ".join(str(o["cols"]) for o in f["outputs"])
            lines.append(f"static const int {sym}_in_sizes[] = {{{ins}}};")
            lines.append(f"static const int {sym}_out_rows[] = {{{orows}}};")
            lines.append(f"static const int {sym}_out_cols[] = {{{ocols}}};")
            rows.append(f'  {{{c_string_literal(lane_name(fname, width))}, &{sym}, '
                        f'&{sym}_work, {len(f["inputs"])}, {len(f["outputs"])}, {sym}_in_sizes, '
                        f'{sym}_out_rows, {sym}_out_cols}},')
    # the instruction-set tiers: the same inputs and outputs as the function
    for fname, tier, sym in isa_rows:
        f, base = by_name[fname], by_name[fname]["symbol"]
        work = f"{base}_work" if sym == base else isa_symbol(f"{base}_work", tier)
        rows.append(f'  {{{c_string_literal(f"{fname}@{tier}")}, &{sym}, &{work}, '
                    f'{len(f["inputs"])}, {len(f["outputs"])}, {base}_in_sizes, '
                    f'{base}_out_rows, {base}_out_cols}},')
    dm = manifest["dims"]
    offsets = ",\n".join(f"  .{k} = {v}" for k, v in entry_offsets(manifest).items())
    lines += [f"static const smic_function_entry smic_{name}_functions[] = {{", *rows, "};", "",
              f"static const char smic_{name}_manifest[] =",
              c_string_literal(json.dumps(manifest, indent=1)) + ";", "",
              f"static const smic_model_entry smic_{name}_entry = {{",
              "  .abi_version = SMIC_MODEL_ABI_VERSION,",
              "  .struct_size = sizeof(smic_model_entry),",
              "  .function_entry_size = sizeof(smic_function_entry),",
              "  .generator_version = "
              f'{c_string_literal(manifest["versions"]["smic_codegen"])},',
              f'  .name = {c_string_literal(name)},',
              f"  .functions = smic_{name}_functions,",
              f"  .n_functions = sizeof(smic_{name}_functions) / sizeof(smic_{name}_functions[0]),",
              f"  .manifest = smic_{name}_manifest,",
              f"  .nq = {dm['nq']}, .nv = {dm['nv']}, .ny = {dm['ny']}, .m = {dm['m']}, "
              f".dim_ee = {dm['dim_ee']},",
              f"  .velocity_is_qdot = {1 if dm['velocity_is_qdot'] else 0},",
              offsets + "};", "",
              f"const smic_model_entry* smic_{name}_model_entry(void) {{ return &smic_{name}_entry; }}",
              "#ifdef SMIC_MODEL_SHARED",
              "__attribute__((visibility(\"default\"))) const smic_model_entry* "
              f"SMIC_MODEL_ENTRY_FN(void) {{ return &smic_{name}_entry; }}",
              "#endif", ""]
    return "\n".join(lines)


@dataclass
class GeneratedModel:
    """What :func:`generate_model` wrote for one model."""

    name: str
    directory: Path
    sources: list   # C sources (compile each separately), entry last
    manifest: dict
    kinds: dict = None  # source path -> key of smic_codegen.sources.UNIT_FLAGS (or "lanes")


def generate_model(desc, out: str | Path, lanes=(), clones: bool = True,
                   groups=VARIANT_GROUPS, tiers=(), compiled_for: str | None = None
                   ) -> GeneratedModel:
    """Generate one model description into ``out/<name>/`` (closed-loop, terms, entry C +
    manifest).

    The one code path of the build (every registered model) and of
    :func:`smic.compile_model` (a user model at run time).

    Parameters
    ----------
    lanes : sequence of int
        Lane widths to generate the stage functions' lane forms at (``smic_<name>_lanes.c``,
        compiled with ``LANE_FLAGS``); empty (the default): none, and no lane file.
    clones : bool
        Per width, AVX-512 / AVX2 / portable bodies chosen at load time
        (:func:`smic_codegen.lanes.lane_c`).
    groups : sequence of str
        The variant groups (:data:`smic_codegen.sources.VARIANT_GROUPS`) the library holds
        (default: all, as the built-ins); the closed-loop functions of the others are not
        emitted.
    tiers : sequence of str
        Instruction-set tiers (:data:`smic_codegen.sources.ISA_TIERS`) to write a twin of every
        stage unit for (``cl_<g>_<suffix>.c``, the built-ins' portable build: the core calls
        the best one the CPU has).
    compiled_for : str, optional
        The tier the stage units themselves are compiled for (a user model compiled on the
        machine that runs it): the function table lists them as that tier, so that the core
        refuses the library on a CPU without it.

    The manifest's ``content_hash`` covers the scalar code and the manifest without its
    ``lanes`` entry: the lane forms are equal to the scalar code bit for bit, so a model has
    one hash whether or not they were built.
    """
    out = Path(out)
    # the name reaches C identifiers, file names and the build: an identifier, nothing else
    name = c_identifier(desc.name, "model name")
    groups = check_groups(groups)
    fs = build(desc)
    unknown = {g.group for g in fs.functions} - {None, *VARIANT_GROUPS}
    if unknown:  # a variant without a group of smic_codegen.sources: it could never be built
        raise ValueError(f"closed-loop functions of variant group(s) {sorted(unknown)}: add "
                         "them to smic_codegen.sources.VARIANT_GROUPS")
    mdir = out / name
    mdir.mkdir(parents=True, exist_ok=True)
    prefix = f"smic_{name}_"
    kept = held(fs, groups)
    renamed = {g.name: _renamed(prefix, g.fn) for g in kept}
    by_unit = {u: [] for u, _ in units(groups)}
    for g in kept:
        if g.group is not None:
            by_unit[unit_name(g.group, g.hot)].append(renamed[g.name])
    # the group-less functions: TERMS_PARTS files balanced by instruction count (greedy,
    # largest first).  Each function's code does not depend on its file, so results do not.
    parts = [by_unit[unit_name(None, False, k)] for k in range(1, TERMS_PARTS + 1)]
    for f in sorted((renamed[g.name] for g in kept if g.group is None),
                    key=lambda f: -f.n_instructions()):
        min(parts, key=lambda h: sum(g.n_instructions() for g in h)).append(f)
    for part in parts:  # manifest order within a file (deterministic, readable)
        part.sort(key=lambda f: [g.name for g in kept].index(f.name()[len(prefix):]))
    # the closed-loop units are always called with every pointer set: no NULL tests (_dense_io)
    texts = {stem(name, u): _generate_c(mdir, stem(name, u), fns, dense_io=u.startswith("cl_"))
             for u, fns in by_unit.items()}
    manifest = manifest_of(fs, groups)
    digest = hashlib.sha256()
    for st in sorted(texts):
        digest.update(texts[st][0].encode())
    digest.update(json.dumps(manifest, sort_keys=True).encode())
    manifest["content_hash"] = digest.hexdigest()
    manifest["lanes"] = lanes_manifest(fs, lanes, groups)
    # the stage units' instruction-set twins: the same text, renamed (after the hash: the
    # same code whatever the tier)
    if compiled_for is not None and tiers:
        raise ValueError("generate_model: tiers (twins) and compiled_for exclude each other")
    isa_rows = []
    for u, kind in units(groups):
        if kind != "stage":
            continue
        fnames = [f.name()[len(prefix):] for f in by_unit[u]]
        if compiled_for is not None:
            isa_suffix(compiled_for)  # names an unknown tier
            isa_rows += [(fn, compiled_for, prefix + fn) for fn in fnames]
        for t in tiers:
            c_text, h_text = texts[stem(name, u)]
            texts[f"{stem(name, u)}_{isa_suffix(t)}"] = (_isa_twin(c_text, prefix, t),
                                                        _isa_twin(h_text, prefix, t))
            isa_rows += [(fn, t, isa_symbol(prefix + fn, t)) for fn in fnames]
    stems = list(texts)
    if lanes:  # from the very Function objects the scalar C was generated from
        texts[lanes_stem(name)] = lane_c([renamed[n] for n in manifest["lanes"]["functions"]],
                                         widths=lanes, clones=clones)
    def banner(what: str) -> str:
        return ("/* " + c_comment(f"smic generated code for model '{name}' (codegen "
                                  f"{__version__}, CasADi {ca.__version__}, {what}). Do not "
                                  "edit: regenerate with `python -m smic_codegen --out DIR`.")
                + " */\n")

    # a unit's banner does not name the library's hash: its text (and object file) stays the
    # same whatever else the library holds, so a superset build reuses its object
    for st, (c_text, h_text) in texts.items():
        _write_if_changed(mdir / f"{st}.c", banner("unit " + st) + c_text)
        _write_if_changed(mdir / f"{st}.h", banner("unit " + st) + h_text)
    entry = mdir / f"smic_{name}_entry.c"
    _write_if_changed(entry, entry_c(name, manifest,
                                     banner(f"hash {manifest['content_hash'][:16]}"), stems,
                                     isa_rows))
    _write_if_changed(mdir / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    kinds = {mdir / f"{st}.c": kind
             for st, kind in model_units(name, groups, bool(lanes), tuple(tiers))}
    return GeneratedModel(name, mdir, list(kinds), manifest, kinds)


def generate(out: str | Path, models=None, lanes: bool = False, widths=None,
             tiers=()) -> list[Path]:
    """Generate all (or the named) built-in models into ``out``; return the written C sources.

    ``lanes``: also their lane forms at every width of :data:`smic_codegen.lanes.WIDTHS` (or of
    ``widths``), with load-time clones (``cmake -DSMIC_LANES=ON``).  ``tiers``: the stage units'
    instruction-set twins (``cmake -DSMIC_ISA_TIERS=...``).

    Besides the per-model files, writes ``out/registry_table.inc``: the list of the built-ins'
    entry functions that ``cpp/src/registry.cpp`` includes.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(MODELS) if not models or models == ["all"] else list(models)
    sources, decls, table = [], [], []
    for name in names:
        g = generate_model(get(name), out, lanes=(widths or WIDTHS) if lanes else (),
                           tiers=tiers)
        sources += g.sources
        decls.append(f"const smic_model_entry* smic_{name}_model_entry(void);")
        table.append(f"  &smic_{name}_model_entry,")
    inc = ["// Generated by smic_codegen. Do not edit.", "// clang-format off",
           'extern "C" {', *decls, "}",
           "static const smic_model_entry* (*const kModelEntries[])(void) = {", *table, "};",
           "static const int kModelCount = sizeof(kModelEntries) / sizeof(kModelEntries[0]);", ""]
    _write_if_changed(out / "registry_table.inc", "\n".join(inc))
    return sources
