"""Export the SMIC controller of a model as a dependency-free C99 library (docs/deploy.md).

The law is the one the closed loop simulates: :func:`controller_functions` evaluates
:func:`smic_codegen.controller.control_law` (non-nominal: every gain and switch from ``pc``, the
controller's model ``pm``) on measured ``q``, ``qd`` and contact force, and CasADi writes its C.
Around it, templates (``templates/``) give the API of a sampled-data controller (references,
road input, the controller's states advanced once per control period as smic's zero-order hold
does in ``cpp/src/step.cpp``), a Makefile, a CMakeLists.txt and a README with the I/O contract.
With ``harness`` the generated plant of the same model (the closed-loop right-hand side smic runs
in a hold period) and a C main that couples the two are written to ``harness/``.

The generator knows no config: :func:`write_export` takes the exported values (parameter
vectors, references, road, run settings) as plain numbers from ``smic.export``.
"""

from __future__ import annotations

import re
from pathlib import Path
from string import Template

import casadi as ca

from . import __version__
from .closed_loop import INPUT_NAMES, Symbols, closed_loop
from .contact import contact, generalized_contact_force
from .controller import control_law, initial_compensator_state, saturated
from .cstrings import C99_MAX_LITERAL, c_comment, c_identifier, c_string_literal, hash_comment
from .description import ModelDescription
from .emit import _generate_c, _renamed
from .terms import ModelTerms, cse_function

TEMPLATES = Path(__file__).resolve().parent / "templates"

#: inputs of the exported law, in order (the C wrapper passes them so)
LAW_INPUTS = ["q", "qd", "f_contact", "z", "ref", "road", "pm", "pc"]
#: its outputs
LAW_OUTPUTS = ["u", "zdot", "s", "e"]

#: README mark of a parameter the exported law does not read (CasADi sparsity, not a list)
NOT_READ = "**not read by the law of this export (nominal variant)**; "
#: flags the export's C needs whatever else is given (the Makefile adds them to a user's CFLAGS):
#: ISO C99, and no contraction of a*b+c into an FMA (GNU C modes and clang contract by
#: default; smic's own generated C has none on its baseline ISA), so the bits stay smic's
REQUIRED_FLAGS = ("-std=c99", "-ffp-contract=off")

#: a parameter of a function definition of CasADi's C (``casadi_int* iw``, ``int mem``)
_C_DEF = re.compile(r"^(?:[A-Za-z_]\w*[ *]+)+(\w+)\(([^()]*)\)\s*\{\s*$")


def controller_functions(d: ModelDescription, nominal: bool = False
                         ) -> tuple[ca.Function, ca.Function]:
    """The law ``ctrl_law`` and the initialisation ``ctrl_init`` of model ``d``.

    ``ctrl_law(q (nq), qd (nv), f_contact (dim_ee), z (2m), ref (4m), road (3ny), pm, pc)
    -> u (nslow), zdot (2m), s (m), e (m)``: the commanded generalized force of
    :func:`~smic_codegen.controller.control_law` after the actuator saturation, the rates of ``z = [Z_c, I_s]``, the sliding
    variable and the task error.  ``ctrl_init(q, qd, f_contact, ref, road, pm, pc) -> z0 (2m)``:
    ``[Z_c(0), 0]`` with ``s_c(0) = 0``.  ``f_contact`` is the measured force the robot exerts on
    the environment (world) [N]; its generalized force uses the controller's model ``pm``.

    ``nominal``: the law of smic's nominal fast path (SMIC law on every task row, y_k = measured
    y, no fast law; the entries it does not read are reported by :func:`unused_parameters`),
    which smic simulates for such configs: exporting the variant smic ran keeps the two equal
    to the bit, since the general law's weights (1 * y + 0 * y_qs, ...) round differently.
    """
    S = Symbols(d)
    terms = ModelTerms(d, S)
    m = d.m
    q = ca.SX.sym("q", d.nq)
    v = ca.SX.sym("qd", d.nv)
    f_env = ca.SX.sym("f_contact", d.dim_ee)
    z = ca.SX.sym("z", 2 * m)
    # the nominal law reads the model parameters from S.p: that symbol is the input "pm" then
    pm = S.p if nominal else S.pm
    Qc = generalized_contact_force(terms.f_Jcv(q, pm), f_env)
    ctl = control_law(terms, S, q, v, z[:m], z[m:], f_env, Qc, nominal)
    law = cse_function("ctrl_law", [q, v, f_env, z, S.ref, S.road, pm, S.pc],
                       [saturated(S.C, ctl["tau"]), ca.vertcat(ctl["Zc_dot"], ctl["Is_dot"]),
                        ctl["s"],
                        ctl["e"]], LAW_INPUTS, LAW_OUTPUTS)
    # Z_c(0) as smic's cl_init computes it: always the general law on S.pm
    Qc0 = generalized_contact_force(terms.f_Jcv(q, S.pm), f_env)
    ctl0 = control_law(terms, S, q, v, ca.SX.zeros(m), ca.SX.zeros(m), f_env, Qc0, False)
    z0 = ca.vertcat(initial_compensator_state(S.C, ctl0), ca.SX.zeros(m))
    init = cse_function("ctrl_init", [q, v, f_env, S.ref, S.road, S.pm, S.pc], [z0],
                        [n for n in LAW_INPUTS if n != "z"], ["z0"])
    return law, init


def plant_functions(d: ModelDescription, rigid: bool, nominal: bool) -> tuple[ca.Function, ...]:
    """The harness's plant: ``plant_rhs`` (the closed-loop variant smic runs, with its inputs
    :data:`~smic_codegen.closed_loop.INPUT_NAMES`; with ``hold = [1, u]`` it is the plant under
    the held torque) and ``contact_force(x, p, pe) -> f_env`` (dim_ee,) from the same contact
    model."""
    S = Symbols(d)
    terms = ModelTerms(d, S)
    xdot, _ = closed_loop(terms, S, rigid, nominal)
    rhs = cse_function("plant_rhs", S.inputs, [xdot], INPUT_NAMES, ["xdot"])
    qx, vx = S.x[:d.nq], S.x[d.nq:d.nq + d.nv]
    _, _, f_env, _ = contact(terms, S.E, qx, vx, S.p)
    force = cse_function("contact_force", [S.x, S.p, S.pe], [f_env], ["x", "p", "pe"],
                         ["f_env"])
    return rhs, force


def unused_parameters(law: ca.Function, manifest: dict) -> list[str]:
    """The ``params`` entries (``pm.<name>``, ``pc.<name>``) that ``law`` never reads, found
    from the structural sparsity of its Jacobians (no list of names kept by hand)."""
    ins = {law.name_in(i): i for i in range(law.n_in())}
    sx_in = law.sx_in()
    outs = ca.vertcat(*[ca.vec(o) for o in law.call(sx_in)])
    # column j of d(outputs)/d(part) structurally nonzero <=> entry j of that part is read
    read = {part: set(ca.jacobian(outs, sx_in[ins[part]]).sparsity().get_col())
            for part in ("pm", "pc")}
    unused = []
    for part, layout in (("pm", manifest["layouts"]["p"]), ("pc", manifest["layouts"]["pc"])):
        for e in layout["entries"]:
            size = 1
            for n in e["shape"]:
                size *= n
            if not read[part] & set(range(e["offset"], e["offset"] + size)):
                unused.append(f"{part}.{e['name']}")
    return unused


def _num(x: float) -> str:
    """A double literal that reads back to exactly ``x`` (repr is the shortest round trip;
    infinities as C99's ``HUGE_VAL``, which needs ``<math.h>``)."""
    x = float(x)
    if x != x:
        raise ValueError(f"cannot export the non-finite value {x}")
    if x in (float("inf"), float("-inf")):  # e.g. u_max of a saturation that is off
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    return repr(x)


def _nums(values) -> str:
    return ", ".join(_num(v) for v in values)


def _literal(text, field: str) -> str:
    """``text`` as a C string literal of the export (at most C99's length, one line)."""
    return c_string_literal(text, width=C99_MAX_LITERAL, field=field, max_bytes=C99_MAX_LITERAL)


def _strings(values, field: str) -> str:
    return ", ".join(_literal(v, f"{field}[{i}]") for i, v in enumerate(values))


def _md(text) -> str:
    """``text`` for one line (or table cell) of the README: no line break, no cell break."""
    return re.sub(r"[\x00-\x1f\x7f]", " ", str(text)).replace("|", "\\|")


def void_unused_parameters(c_text: str) -> str:
    """CasADi's C with ``(void)name;`` at the top of every function whose parameter ``name``
    its body never reads (``iw``, ``w``, ``mem``), so that ``-Wall -Wextra -Werror`` builds it.

    A cast to void compiles to nothing: the computation, and every bit of it, is unchanged.
    """
    lines = c_text.split("\n")
    out = []
    for i, line in enumerate(lines):
        out.append(line)
        m = _C_DEF.match(line)
        if not m or m.group(2).strip() in ("", "void"):
            continue
        end = next((j for j in range(i + 1, len(lines)) if lines[j] == "}"), len(lines))
        body = "\n".join(lines[i + 1:end])
        names = [re.findall(r"\w+", p)[-1] for p in m.group(2).split(",")]
        unused = [n for n in names if not re.search(rf"\b{n}\b", body)]
        if unused:
            out.append("  " + " ".join(f"(void){n};" for n in unused))
    return "\n".join(out)


def _work(fns) -> dict:
    return {"sz_arg": max(f.sz_arg() for f in fns), "sz_res": max(f.sz_res() for f in fns),
            "sz_iw": max(max(f.sz_iw() for f in fns), 1),
            "sz_w": max(max(f.sz_w() for f in fns), 1)}


def _render(name: str, **values) -> str:
    return Template((TEMPLATES / name).read_text()).substitute(values)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _param_entries(manifest: dict) -> list[dict]:
    """``params = [pm, pc]``: the manifest's ``p`` layout (as ``pm.<name>``) then ``pc``."""
    rows, base = [], 0
    for prefix, layout in (("pm", manifest["layouts"]["p"]), ("pc", manifest["layouts"]["pc"])):
        for e in layout["entries"]:
            shape = list(e["shape"]) + [1] * (2 - len(e["shape"]))
            rows.append({"name": f"{prefix}.{e['name']}", "offset": base + e["offset"],
                         "rows": shape[0], "cols": shape[1], "size": shape[0] * shape[1],
                         "unit": e.get("unit", ""), "doc": e.get("doc", "")})
        base += layout["size"]
    return rows


def write_export(d: ModelDescription, manifest: dict, out, *, name: str, values: dict,
                 cflags: tuple, harness: dict | None = None, source: str = "") -> list[Path]:
    """Write the controller library (and optionally the harness) into ``out``.

    Parameters
    ----------
    d : ModelDescription
        The model (the same description its manifest was generated from).
    manifest : dict
        The model's manifest (names, units, layouts, roles).
    out : path
        The export folder (created).
    name : str
        Library name: files ``smic_ctrl_<name>.*``.
    values : dict
        ``pm`` (np,), ``pc`` (npc,), ``period`` [s], ``ref_x0``, ``ref_v0``, ``F_d`` (m,),
        ``blends`` (rows ``[row, t0, dv, T, kind]``), ``road_kind`` (0 none, 1 step, 2 sine),
        ``road_amp`` (ny,), ``road_t0`` [s], ``road_freq`` [Hz].
    cflags : tuple of str
        The compiler flags of smic's generated C (written into the Makefile and CMakeLists.txt).
    harness : dict, optional
        ``p``, ``pe``, ``x0`` (nq + nv,), ``dt``, ``nsteps``, ``hold_every``, ``record_every``,
        ``rigid``, ``nominal``: write ``harness/`` for this run.
    source : str
        What was exported (for the banners).

    Returns
    -------
    list of Path
        The files written.
    """
    prefix = f"smic_ctrl_{c_identifier(name, 'export name')}"
    PREFIX = prefix.upper()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dims = manifest["dims"]
    m, ny = dims["m"], dims["ny"]
    layouts = manifest["layouts"]
    npm, npc = layouts["p"]["size"], layouts["pc"]["size"]
    for key, n in (("pm", npm), ("pc", npc), ("ref_x0", m), ("ref_v0", m), ("F_d", m),
                   ("road_amp", ny)):
        if len(values[key]) != n:
            raise ValueError(f"export values[{key!r}] has {len(values[key])} entries; model "
                             f"{d.name} needs {n}")
    if not values["period"] > 0:
        raise ValueError(f"export values['period'] = {values['period']}: must be > 0 s")
    if not values.get("state_bound", float("inf")) > 0:
        raise ValueError(f"export values['state_bound'] = {values['state_bound']}: must be > 0")
    banner = (f"Generated by smic_codegen {__version__} (CasADi {ca.__version__}) from "
              f"{source or 'model ' + d.name}. Do not edit: re-export.")
    written = []
    nominal = bool(values.get("nominal", False))
    law, init = controller_functions(d, nominal)
    unused = set(unused_parameters(law, manifest)) if nominal else set()
    fns = [_renamed(prefix + "_", f) for f in (law, init)]
    c_text, h_text = _generate_c(out, prefix + "_law", fns)
    c_banner = f"/* {c_comment(banner)} */\n"
    written.append(_write(out / f"{prefix}_law.c", c_banner + void_unused_parameters(c_text)))
    written.append(_write(out / f"{prefix}_law.h", c_banner + h_text))
    work = _work(fns)
    entries = _param_entries(manifest)
    params = list(values["pm"]) + list(values["pc"])
    sub = dict(banner=c_comment(banner), model=c_comment(d.name), prefix=prefix, PREFIX=PREFIX,
               GUARD=f"{PREFIX}_H", nq=dims["nq"], nv=dims["nv"], nu=dims["nslow"], m=m, ny=ny,
               dim_ee=dims["dim_ee"], nz=2 * m, nref=4 * m, nroad=3 * ny, npm=npm, npc=npc,
               nparam=npm + npc, period=_num(values["period"]), nentries=len(entries),
               state_bound=_num(values.get("state_bound", float("inf"))), **work)
    written.append(_write(out / f"{prefix}.h", _render("ctrl.h.in", **sub)))
    written.append(_write(out / f"{prefix}.c", _ctrl_c(manifest, values, sub, entries, params)))
    flags = " ".join(cflags)
    written.append(_write(out / "Makefile", _render(
        "Makefile.in", banner=hash_comment(banner), prefix=prefix, cflags=flags,
        required=" ".join(REQUIRED_FLAGS))))
    written.append(_write(out / "CMakeLists.txt", _render(
        "CMakeLists.txt.in", banner=hash_comment(banner), prefix=prefix, cmake_cflags=flags,
        cmake_required=" ".join(REQUIRED_FLAGS[1:]))))
    written.append(_write(out / "README.md", _readme(d, manifest, banner, source, prefix, sub,
                                                     entries, params, unused, bool(harness))))
    if harness:
        written += _write_harness(d, out / "harness", prefix, PREFIX, banner, harness)
    return written


def _ctrl_c(manifest: dict, values: dict, sub: dict, entries: list, params: list) -> str:
    """``smic_ctrl_<name>.c``: every name, unit and doc a C string literal (:func:`_literal`)."""
    coords = manifest["coordinates"]
    actuated = [a["coordinate"] for a in manifest["roles"]["actuated"]]
    param_rows = ",\n".join(
        f'  {{{_literal(e["name"], "parameter name")}, {e["offset"]}, {e["rows"]}, {e["cols"]}, '
        f'{_literal(e["unit"], e["name"] + ".unit")}, {_literal(e["doc"], e["name"] + ".doc")}}}'
        for e in entries)
    blends = values["blends"]
    c_sub = dict(sub, q_names=_strings([c["name"] for c in coords], "coordinates"),
                 qd_names=_strings(manifest["velocities"], "velocities"),
                 u_names=_strings(actuated, "actuated"),
                 task_names=_strings(manifest["task"]["rows"], "task.rows"),
                 ee_names=_strings(manifest["ee_axes"], "ee_axes"), param_rows=param_rows,
                 default_params="  " + _nums(params), ref_x0=_nums(values["ref_x0"]),
                 ref_v0=_nums(values["ref_v0"]), F_d=_nums(values["F_d"]),
                 n_blends=len(blends),
                 blends=", ".join("{" + _nums(b) + "}" for b in blends) or "{0, 0, 0, 1, 0}",
                 road_kind=int(values["road_kind"]), road_amp=_nums(values["road_amp"]),
                 road_t0=_num(values["road_t0"]), road_freq=_num(values["road_freq"]))
    return _render("ctrl.c.in", **c_sub)


def _readme(d, manifest: dict, banner: str, source: str, prefix: str, sub: dict, entries: list,
            params: list, unused: set, harness: bool) -> str:
    """The export's README.md: the I/O contract and the parameter table (every name, unit and
    doc on one line of its cell, :func:`_md`)."""
    dims, coords = manifest["dims"], manifest["coordinates"]
    actuated = manifest["roles"]["actuated"]
    vunits = manifest["channels"]["state_units"][dims["nq"]:dims["nq"] + dims["nv"]]
    table = "\n".join(
        f"| `{_md(e['name'])}` | {e['offset']} | {e['rows']}×{e['cols']} | {_md(e['unit'])} | "
        f"{_table_value(params[e['offset']:e['offset'] + e['size']])} | "
        f"{NOT_READ if e['name'] in unused else ''}"
        f"{_md(e['doc'])} |" for e in entries)
    harness_row = ("| `harness/` | the equivalence harness: this controller on the generated "
                   "plant of the model, `make harness && harness/harness OUT.bin` |"
                   if harness else "")
    m, ny, work = dims["m"], dims["ny"], sub
    # the state's size: doubles and ints of the struct (x86-64 alignment, informative)
    state_bytes = 8 * (sub["nparam"] + 2 + 2 * m + 4 * m + 3 * ny + 2 * m + 1 + work["sz_w"]) \
        + 4 * (4 + work["sz_iw"])

    def names(items) -> str:
        return _md(", ".join(str(x) for x in items))

    return _render(
        "README.md.in", banner=_md(banner), prefix=prefix, PREFIX=sub["PREFIX"],
        model=_md(d.name), source=_md(source or f"model {d.name}"), harness_row=harness_row,
        nq=dims["nq"], nv=dims["nv"], nu=dims["nslow"], m=m, ny=ny, dim_ee=dims["dim_ee"],
        nz=2 * m, nparam=sub["nparam"], period=sub["period"], state_bound=sub["state_bound"],
        q_list=names(c["name"] for c in coords),
        q_units=names(sorted(set(c["unit"] for c in coords))),
        qd_list=names(manifest["velocities"]), qd_units=names(sorted(set(vunits))),
        ee_list=names(manifest["ee_axes"]), u_list=names(a["coordinate"] for a in actuated),
        u_units=names(sorted(set(a["unit"] for a in actuated))),
        task_list=names(manifest["task"]["rows"]), state_bytes=state_bytes,
        param_table=table)


def _table_value(v) -> str:
    return ", ".join(f"{x:.6g}" for x in v) if len(v) <= 4 else f"{len(v)} values"


def _write_harness(d, hdir: Path, prefix: str, PREFIX: str, banner: str, run: dict) -> list:
    hdir.mkdir(parents=True, exist_ok=True)
    rhs, force = plant_functions(d, bool(run["rigid"]), bool(run["nominal"]))
    fns = [_renamed(prefix + "_", f) for f in (rhs, force)]
    c_text, h_text = _generate_c(hdir, prefix + "_plant", fns)
    c_banner = f"/* {c_comment(banner)} */\n"
    written = [_write(hdir / f"{prefix}_plant.c", c_banner + void_unused_parameters(c_text)),
               _write(hdir / f"{prefix}_plant.h", c_banner + h_text)]
    sub = dict(banner=c_comment(banner), prefix=prefix, PREFIX=PREFIX, model=c_comment(d.name),
               np=len(run["p"]), p=_nums(run["p"]), npe=len(run["pe"]), pe=_nums(run["pe"]),
               x0=_nums(run["x0"]), dt=_num(run["dt"]), nsteps=int(run["nsteps"]),
               hold_every=int(run["hold_every"]), record_every=int(run["record_every"]),
               **_work(fns))
    written.append(_write(hdir / "harness.c", _render("harness.c.in", **sub)))
    return written
