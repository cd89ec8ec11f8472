"""Run metrics by role, for any model: one table of definitions, NumPy and C++ from it.

* :mod:`~smic.analysis.definitions`: THE table (:data:`METRIC_KINDS`) and what is derived
  from it: the metric names and units of a model, the docs table.
* :func:`analyze`: the metrics of a recorded :class:`~smic.SimResult` (NumPy).
* :mod:`~smic.analysis.signals`: the low-level reductions (masked mean/max, last exit from a
  band, contact time).
* :mod:`~smic.analysis.channels`: the channels the metrics read, by role.
* :mod:`~smic.analysis.criteria`: declared acceptance criteria evaluated on the metrics.

The C++ batch runner (``smic.sweep``) computes the same metrics online; its kinds are checked
against the table when this package is imported.
"""

from .. import _core
from .analyze import MetricParams, analyze
from .channels import RoleChannels, metric_channel_indices, role_channels
from .definitions import (METRIC_KINDS, MetricKind, check_core_kinds, markdown_table,
                          metric_definitions, metric_layout, metric_names, metric_units)

check_core_kinds(_core.METRIC_KINDS)

__all__ = ["METRIC_KINDS", "MetricKind", "MetricParams", "RoleChannels", "analyze",
           "markdown_table", "metric_channel_indices", "metric_definitions", "metric_layout",
           "metric_names", "metric_units", "role_channels"]
