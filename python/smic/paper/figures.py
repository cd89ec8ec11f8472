"""The paper's figure sets, registered under the entry-point group ``smic.figures``.

``figures = "paper.model1"`` in a config makes ``smic run`` draw Figs. 3–17 (model 1);
``"paper.model2"`` the Figs. 19–22 analogues (model 2).  Each is ``(result, out) -> [paths]``.
"""

from __future__ import annotations


def model1(result, out):
    """Figs. 3–17 of one model-1 run (:func:`smic.paper.figures_model1.plot_model1`)."""
    from .figures_model1 import plot_model1

    return plot_model1(result, out)


def model2(result, out):
    """The Figs. 19–22 analogues of one model-2 run (:func:`smic.paper.figures_model2.plot_model2`)."""
    from .figures_model2 import plot_model2

    return plot_model2(result, out, prefix=(result.config.name or "model2").replace("-", "_"))
