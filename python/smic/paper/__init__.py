"""The seed paper inside smic: Salehi & Vossoughi's sliding mode impedance control of
flexible-base mobile manipulators, reproduced (docs/method.md).

Everything specific to the paper lives here and plugs into the library through entry points
(``pyproject.toml``), as a package of your own robot's scenarios would: the scenarios
(:mod:`.scenarios`), the acceptance tables (``tables/*.toml``) and the metrics they name
(:mod:`.metrics_model1`, :mod:`.metrics_model2`, namespace ``paper``), the figure layouts of
Figs. 3–22 (:mod:`.figures`), the studies of the paper's assertions (:mod:`.studies`) and
``smic reproduce`` (:mod:`.reproduce`).  The library (the rest of ``smic``) never names the two
built-in models.
"""
