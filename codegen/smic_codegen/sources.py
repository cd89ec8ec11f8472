"""The translation units of a generated model: which C files, which functions, which flags.

No CasADi here: ``smic.compile`` reads it for a cache key without importing the generator, and
CMake reads it (``python -m smic_codegen --list-sources``) at configure time.

Variant groups
--------------
The closed-loop right-hand sides come in variants (``codegen/smic_codegen/closed_loop.py``);
each belongs to a *variant group*, named in :data:`VARIANT_GROUPS`.  A library holds a subset of
the groups: the built-ins all of them, a user model (``smic.compile_model``) by default only
:data:`DEFAULT_GROUPS` (what a default run calls); the others are compiled on first use.
Everything without a group (the model API and ``cl_init``) is always built.

Files (``smic_<model>_<unit>.c``)
---------------------------------
Per held group ``g``: ``cl_<g>`` (its stage functions, called at every RK stage) and
``cl_<g>_rec`` (the rest of the group: the ``*_aux`` twins, called at recorded steps); the
group-less functions in :data:`TERMS_PARTS` files ``terms1`` ... (balanced by instruction
count); the entry file.  One file per variant group keeps a function's file, and so its object
file, the same whatever other groups a library holds; small files keep both cores busy.
"""

from __future__ import annotations

#: the closed-loop variant groups, in file order (closed_loop.py assigns every variant to one)
VARIANT_GROUPS = ("nominal", "general", "rigid")
#: what a user model's library holds unless asked for more: the default run's variant
DEFAULT_GROUPS = ("nominal",)
#: number of C files the group-less functions (model API, cl_init) are spread over
TERMS_PARTS = 2

#: compiler flags per kind of unit.  Stage functions: -O2 (-O3 buys nothing on the long
#: straight-line code, bench/README.md); -fno-math-errno lets GCC inline sqrt and merge sin/cos
#: of one angle (no -ffast-math: NaN/Inf semantics kept, so divergence detection works).  The
#: rarely called rest (record-rate twins, the model API, the entry table) at -Og, which GCC
#: compiles in about half the CPU time of -O1 and 1/3 of -O2 (UR5 twin: 1.9 / 3.3 / ~5 s) for
#: +1 % on a Panda step recorded every 5th step (-O0: +12 %).  IEEE semantics are the same at
#: every level (no reassociation; no contraction on the baseline ISA), so results do not
#: depend on it (checked: tests/test_compile.py, the user twin of model 1 bit for bit).
UNIT_FLAGS = {"stage": ("-O2", "-fno-math-errno"), "rare": ("-Og", "-fno-math-errno")}


def unit_name(group: str | None, stage: bool, part: int = 1) -> str:
    """The unit (file stem without ``smic_<model>_``) of a function of ``group`` (None: the
    group-less functions, then ``part`` in 1..TERMS_PARTS picks the file)."""
    if group is None:
        return f"terms{part}"
    return f"cl_{group}" if stage else f"cl_{group}_rec"


def units(groups) -> list[tuple[str, str]]:
    """``[(unit, kind)]`` of a library holding ``groups`` (a subset of VARIANT_GROUPS), in file
    order, without the entry file (kind "rare"); ``kind`` is a key of :data:`UNIT_FLAGS`."""
    check_groups(groups)
    out = []
    for g in VARIANT_GROUPS:
        if g in groups:
            out += [(unit_name(g, True), "stage"), (unit_name(g, False), "rare")]
    out += [(unit_name(None, False, k), "rare") for k in range(1, TERMS_PARTS + 1)]
    return out


def check_groups(groups) -> tuple[str, ...]:
    """``groups`` as a tuple in :data:`VARIANT_GROUPS` order; ValueError naming an unknown one."""
    bad = [g for g in groups if g not in VARIANT_GROUPS]
    if bad:
        raise ValueError(f"variant group(s) {bad}: unknown; the groups are "
                         f"{', '.join(VARIANT_GROUPS)}")
    return tuple(g for g in VARIANT_GROUPS if g in groups)


def stem(model: str, unit: str) -> str:
    """File stem of ``unit`` of ``model``."""
    return f"smic_{model}_{unit}"


def lanes_stem(model: str) -> str:
    """Stem of the lane-form C file of ``model`` (compiled with the lane flags)."""
    return f"smic_{model}_lanes"


def model_units(model: str, groups=VARIANT_GROUPS, lanes: bool = False) -> list:
    """``[(stem, kind)]`` of every C file of ``model`` holding ``groups``, the entry file last;
    ``kind`` keys :data:`UNIT_FLAGS`, or is ``"lanes"`` (the lane file: the stage flags and the
    lane flags of ``smic.compile`` / codegen/CMakeLists.txt)."""
    out = [(stem(model, u), kind) for u, kind in units(groups)]
    if lanes:
        out.append((lanes_stem(model), "lanes"))
    return out + [(stem(model, "entry"), "rare")]


def planned_sources(out, models, lanes: bool = False) -> list:
    """``[(path, flags)]`` of the C files ``python -m smic_codegen --out OUT`` writes for the
    built-ins ``models`` (all variant groups), for CMake; the lane file gets the stage flags
    (CMake adds its lane flags)."""
    rows = []
    for m in models:
        for st, kind in model_units(m, VARIANT_GROUPS, lanes):
            rows.append((out / m / f"{st}.c", UNIT_FLAGS["stage" if kind == "lanes" else kind]))
    return rows
