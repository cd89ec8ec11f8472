"""The one list of built-in models.  Everything else (C++ table, Python, tests) derives from it."""

from __future__ import annotations

from .models.model1 import SPEC as _MODEL1
from .models.model2 import SPEC as _MODEL2

#: name -> model description (:class:`smic_codegen.spec.ModelSpec`), in registration order
MODELS = {
    "model1": _MODEL1,
    "model2": _MODEL2,
}


def get(name: str):
    """Return the generator's description of the model registered as ``name``.

    Returns
    -------
    smic_codegen.spec_model.SpecDescription
        ``.spec`` is the registered :class:`~smic_codegen.spec.ModelSpec`.
    """
    try:
        spec = MODELS[name]
    except KeyError:
        raise KeyError(f"unknown model {name!r}; registered: {sorted(MODELS)}") from None
    from .spec_model import SpecDescription  # CasADi only where a description is interpreted

    return SpecDescription(spec)
