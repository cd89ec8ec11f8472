"""Closed-loop variants specialised at build time: THE table, and how each is emitted.

A specialisation is a stage function ``<parent>_<tag>`` (same inputs and output as its parent
``cl_rhs``, ``cl_rhs_rigid`` or ``cl_rhs_nominal``) generated with some entries of ``pc`` fixed
to the values a run-fixed choice gives them (e.g. the zero off-diagonals of diagonal gain
matrices), so CSE and CasADi's constant folding drop the work they feed; and a predicate
``<parent>_<tag>_holds(pc) -> 1 | 0`` that says whether a run's ``pc`` has exactly those values.

Only exact identities are dropped (``0 * a``, ``a + 0``, ``1 * a``), so where the assumptions
hold a specialisation computes the parent's value **bit for bit** (up to the sign of an exact
zero, which no later operation of the closed loop distinguishes; ``tests/test_variants.py``
compares whole trajectories).  The core (``cpp/src/registry.cpp`` finds every ``*_holds`` in the
function table, ``smic::reset`` calls them) runs a run's stages with the first specialisation of
its parent whose predicate holds, else the parent; ``RunOptions.specialise = False`` forces the
parent.  The recorded ``*_aux`` twins and the lane forms stay the parent's (same values), so a
specialisation adds one stage function and one tiny predicate per model.

Adding a variant is adding a row to :data:`SPECIALISATIONS`; nothing else lists them (the
manifest's ``specialisations`` is written from here, the core discovers them by name).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .schema import Layout

#: the (m, m) gain matrices of ``pc`` that the SMIC law (23) and the compensator (15) read
SMIC_GAINS = ("F1", "F2", "A", "K1", "K2", "K3", "F2A", "F2K1", "F1_F2K2", "F2K3")


@dataclass(frozen=True)
class Specialisation:
    """One row of the variant table.

    Parameters
    ----------
    tag : str
        Suffix of the function names: ``<parent>_<tag>`` and ``<parent>_<tag>_holds`` (the
        core finds the parent as the longest stage name that prefixes the function's name).
    parent : str
        The general stage function it specialises (one of ``closed_loop.STAGE_NAMES``).
    diagonal : tuple of str
        Square ``pc`` matrices assumed diagonal (their off-diagonal entries exactly 0).
    fixed : tuple of (str, float)
        Scalar ``pc`` entries assumed to hold one value.
    doc : str
        What the assumption means for a config.
    """

    tag: str
    parent: str
    diagonal: tuple = ()
    fixed: tuple = ()
    doc: str = ""

    @property
    def name(self) -> str:
        return f"{self.parent}_{self.tag}"

    @property
    def holds_name(self) -> str:
        return f"{self.name}_holds"

    def assumed(self, layout: Layout) -> dict:
        """``{pc index: value}`` of every entry the specialisation fixes."""
        offsets, params = layout.offsets(), {p.name: p for p in layout.params}
        out = {}
        for nm in self.diagonal:
            off, p = offsets[nm][0], params[nm]
            r, c = p.shape
            out.update({off + a * c + b: 0.0 for a in range(r) for b in range(c) if a != b})
        for nm, value in self.fixed:
            off, p = offsets[nm][0], params[nm]
            if p.shape:
                raise ValueError(f"specialisation {self.name}: fixed entry {nm} is not a scalar")
            out[off] = float(value)
        return out

    def to_json(self, layout: Layout) -> dict:
        """The manifest's record: the functions of this group and what selects it."""
        return {"name": self.name, "parent": self.parent, "holds": self.holds_name,
                "functions": [self.name, self.holds_name], "doc": self.doc,
                "pc_diagonal": list(self.diagonal),
                "pc_fixed": {k: float(v) for k, v in self.fixed},
                "pc_entries": {str(i): v for i, v in sorted(self.assumed(layout).items())}}


#: THE variant table, most specialised first within a parent (the core takes the first whose
#: assumptions hold).  Measured (bench/README.md "Specialised closed loops"): diagonal gains
#: remove 26 % of model 1's nominal SX instructions and 15 % of model 2's; the other run-fixed
#: choices are already variants (``cl_rhs_nominal``: no fast law, SMIC law on every row, no
#: secondary rows, y_k measured) or too small to pay for a function (contact-force
#: compensation on/off: m multiplications).
SPECIALISATIONS = (
    Specialisation(
        "diag", "cl_rhs_nominal", diagonal=SMIC_GAINS,
        doc="the nominal closed loop with diagonal sliding and compensator gains (F1, F2, A, "
            "K1-K3 and their packed products): the default gains of controller.K_m, B_m, K_f, "
            "k_s as diagonal matrices"),
)


def specialised_function(spec: Specialisation, parent: ca.Function, layout: Layout,
                         pc_index: int = 5) -> ca.Function:
    """The parent stage function with the assumed ``pc`` entries substituted as constants."""
    ins = parent.sx_in()
    assumed = spec.assumed(layout)
    pc = ins[pc_index]
    args = list(ins)
    args[pc_index] = ca.vertcat(*[ca.SX(assumed[i]) if i in assumed else pc[i]
                                  for i in range(pc.numel())])
    return ca.Function(spec.name, ins, parent.call(args),
                       [parent.name_in(i) for i in range(parent.n_in())],
                       [parent.name_out(i) for i in range(parent.n_out())], {"cse": True})


def holds_function(spec: Specialisation, layout: Layout) -> ca.Function:
    """``holds(pc) -> 1`` exactly when every assumed entry has its value (NaN never does)."""
    pc = ca.SX.sym("pc", layout.size)
    ok = ca.SX(1)
    for i, v in sorted(spec.assumed(layout).items()):
        ok = ca.logic_and(ok, pc[i] == v)
    return ca.Function(spec.holds_name, [pc], [ok], ["pc"], ["holds"])
