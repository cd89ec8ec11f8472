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

Instruction-set tiers of the stage units
----------------------------------------
The stage functions are long straight-line code; compiled for x86-64-v4 (AVX-512: 32 vector
registers instead of 16, three-operand instructions) they spill less: the 12-coordinate
Panda's RK4 step 7.5 -> 3.3 us (`SMIC_ISA=baseline python -m smic_bench.scaling` against `python -m smic_bench.scaling`, from bench/python; model 1
and model 2 gain a few % at most).  Each tier in :data:`ISA_TIERS` is compiled
with ``-ffp-contract=off`` (no fused multiply-add: the same IEEE operations as the baseline
code, so every tier gives the same bits) and picked by the core at load time:

* the built-ins (CMake, a portable build) hold the baseline stage unit ``cl_<g>`` and one
  *twin* per tier, ``cl_<g>_<suffix>`` (its symbols renamed), listed in the function table as
  ``<function>@<tier>``; ``cpp/src/registry.cpp`` calls the best tier the CPU has;
* a user model (``smic.compile_model``, compiled on the machine that runs it) compiles its stage
  units once, for the machine's tier (part of the cache key), and lists them as ``@<tier>``
  aliases so that the core knows and refuses the library on a CPU without that tier.

``SMIC_ISA`` (environment: ``baseline``, ``x86-64-v3`` or ``x86-64-v4``) caps the tier (e.g.
``SMIC_ISA=baseline`` to compare against the portable code).
"""

from __future__ import annotations

#: the closed-loop variant groups, in file order (closed_loop.py assigns every variant to one)
VARIANT_GROUPS = ("nominal", "general", "rigid")
#: what a user model's library holds unless asked for more: the default run's variant
DEFAULT_GROUPS = ("nominal",)
#: number of C files the group-less functions (model API, cl_init) are spread over
TERMS_PARTS = 2

#: compiler flags per kind of unit.  Stage functions: -O3 (faster per step than -O2 on user
#: twins of model 1 and 2 timed alternately in one process, an A/B outside bench/run.py; the
#: same bits); -fno-math-errno lets GCC inline
#: sqrt (no -ffast-math: NaN/Inf semantics kept, so divergence detection works).  The
#: rarely called rest (record-rate twins, the model API, the entry table) at -Og, which GCC
#: compiles in about half the CPU time of -O1 and 1/3 of -O2 (UR5 twin: 1.9 / 3.3 / ~5 s) for
#: +1 % on a Panda step recorded every 5th step (-O0: +12 %).  IEEE semantics are the same at
#: every level (no reassociation; no contraction on the baseline ISA), so results do not
#: depend on it (checked: tests/test_compile.py, the user twin of model 1 bit for bit).
UNIT_FLAGS = {"stage": ("-O3", "-fno-math-errno"), "rare": ("-Og", "-fno-math-errno")}

#: the instruction-set tiers of the stage units beyond the baseline, lowest first (the core,
#: cpp/src/registry.cpp, knows these names and how to test the CPU for them)
ISA_TIERS = ("x86-64-v3", "x86-64-v4")
#: every tier and what SMIC_ISA may name
ISA_CHOICES = ("baseline", *ISA_TIERS)
#: flags a tier adds to the stage flags: no contraction into FMA, so the same bits as baseline
ISA_FLAGS = {"baseline": (), **{t: (f"-march={t}", "-ffp-contract=off") for t in ISA_TIERS}}


def isa_suffix(tier: str) -> str:
    """The file and symbol suffix of a tier's twin: ``x86-64-v4`` -> ``v4``."""
    if tier not in ISA_TIERS:
        raise ValueError(f"instruction-set tier {tier!r}: unknown; the tiers are "
                         f"{', '.join(ISA_TIERS)}")
    return tier.rsplit("-", 1)[1]


def unit_flags(kind: str) -> tuple:
    """Compiler flags of a unit of ``kind``: a key of :data:`UNIT_FLAGS`, or ``stage@<tier>``
    (a stage unit compiled for a tier of :data:`ISA_TIERS`)."""
    base, _, tier = kind.partition("@")
    if base not in UNIT_FLAGS or (tier and base != "stage"):
        raise ValueError(f"unit kind {kind!r}: expected one of {sorted(UNIT_FLAGS)} or "
                         "stage@<tier>")
    return UNIT_FLAGS[base] + (ISA_FLAGS[tier] if tier else ())


def unit_name(group: str | None, stage: bool, part: int = 1) -> str:
    """The unit (file stem without ``smic_<model>_``) of a function of ``group`` (None: the
    group-less functions, then ``part`` in 1..TERMS_PARTS picks the file)."""
    if group is None:
        return f"terms{part}"
    return f"cl_{group}" if stage else f"cl_{group}_rec"


def units(groups, tiers=()) -> list[tuple[str, str]]:
    """``[(unit, kind)]`` of a library holding ``groups`` (a subset of VARIANT_GROUPS), in file
    order, without the entry file (kind "rare"); ``kind`` is for :func:`unit_flags`.  ``tiers``:
    the stage units' twins (``cl_<g>_<suffix>``, kind ``stage@<tier>``) of these ISA tiers."""
    check_groups(groups)
    out = []
    for g in VARIANT_GROUPS:
        if g in groups:
            out.append((unit_name(g, True), "stage"))
            out += [(f"{unit_name(g, True)}_{isa_suffix(t)}", f"stage@{t}") for t in tiers]
            out.append((unit_name(g, False), "rare"))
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


def model_units(model: str, groups=VARIANT_GROUPS, lanes: bool = False, tiers=()) -> list:
    """``[(stem, kind)]`` of every C file of ``model`` holding ``groups`` (and the stage units'
    twins of ``tiers``), the entry file last; ``kind`` is for :func:`unit_flags`, or is
    ``"lanes"`` (the lane file: the stage flags and the lane flags of ``smic.compile`` /
    codegen/CMakeLists.txt)."""
    out = [(stem(model, u), kind) for u, kind in units(groups, tiers)]
    if lanes:
        out.append((lanes_stem(model), "lanes"))
    return out + [(stem(model, "entry"), "rare")]


def planned_sources(out, models, lanes: bool = False, tiers=()) -> list:
    """``[(path, flags)]`` of the C files ``python -m smic_codegen --out OUT`` writes for the
    built-ins ``models`` (all variant groups, the stage twins of ``tiers``), for CMake; the lane
    file gets the stage flags (CMake adds its lane flags)."""
    rows = []
    for m in models:
        for st, kind in model_units(m, VARIANT_GROUPS, lanes, tiers):
            rows.append((out / m / f"{st}.c", unit_flags("stage" if kind == "lanes" else kind)))
    return rows


def parse_tiers(text: str) -> tuple:
    """``"x86-64-v3,x86-64-v4"`` (or ``""``) -> the tiers, checked, in :data:`ISA_TIERS` order."""
    tiers = [t for t in (text or "").replace(";", ",").split(",") if t]
    for t in tiers:
        isa_suffix(t)  # names the unknown one
    return tuple(t for t in ISA_TIERS if t in tiers)
