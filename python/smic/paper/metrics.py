"""The ``paper`` metric namespace: ``"paper.<key>"`` in a criterion is ``provide(result)[key]``."""

from __future__ import annotations

from typing import Any


def provide(result: Any) -> dict[str, Any]:
    """The named metrics of the paper's tables for a run of one of its two models.

    Model 1 runs get :func:`smic.paper.metrics_model1.named_metrics`, model 2 runs
    :func:`smic.paper.metrics_model2.named_metrics`; any other model has no paper metrics
    (an empty dict: a criterion that asks for one reports it as unknown).
    """
    model = getattr(getattr(result, "config", None), "model", None)
    if model == "model1":
        from .metrics_model1 import named_metrics
    elif model == "model2":
        from .metrics_model2 import named_metrics
    else:
        return {}
    return named_metrics(result)
