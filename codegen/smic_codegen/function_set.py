"""The standard set of generated functions of a model: the composition of the generator's parts.

Naming contract (see ``codegen/CONVENTIONS.md``): every function is emitted as
``smic_<model>_<name>``.  Model terms (:mod:`smic_codegen.terms`) take ``(q, qd, p)`` in that
order where they need them; the fused closed loop (:mod:`smic_codegen.closed_loop`) evaluates
contact (:mod:`smic_codegen.contact`), the SMIC law (:mod:`smic_codegen.controller`) and the
plant in one expression graph with common subexpressions shared, which is what the C++ step
calls at every RK stage; the recorded channels are named in :mod:`smic_codegen.channels`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .channels import AUX_GROUPS, STATE_GROUPS, channel_list
from .closed_loop import Symbols, closed_loop_functions
from .contact import environment_layout
from .controller import controller_layout
from .description import ModelDescription
from .terms import GenFunction, ModelTerms

__all__ = ["FunctionSet", "GenFunction", "build"]


@dataclass
class FunctionSet:
    """Everything generated for one model: functions, layouts, channel names."""

    desc: ModelDescription
    functions: list = field(default_factory=list)
    layouts: dict = field(default_factory=dict)
    state_names: list = field(default_factory=list)
    aux_names: list = field(default_factory=list)
    aux_units: list = field(default_factory=list)
    state_units: list = field(default_factory=list)


def build(d: ModelDescription) -> FunctionSet:
    """Build the full function set of a model description.

    Dynamics are formulated in the state velocities ``v`` with ``q' = S(q) v`` (``S = I`` for
    holonomic models): ``M_v = S^T M S`` and ``nle_v = S^T RNEA(q, S v, S' v)`` (Lagrange–
    d'Alembert projection, docs/method.md §3.3), so one controller and one closed loop serve
    both kinds.
    """
    S = Symbols(d)
    terms = ModelTerms(d, S)
    fs = FunctionSet(desc=d, functions=closed_loop_functions(terms, S) + terms.emitted())
    fs.layouts = {
        "p": d.plant,
        "pc": controller_layout(d),
        "pe": environment_layout(d),
    }
    fs.state_names, fs.state_units = channel_list(STATE_GROUPS, d)
    fs.aux_names, fs.aux_units = channel_list(AUX_GROUPS, d)
    return fs
