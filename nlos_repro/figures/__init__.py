"""Figures of the notebooks, one module per notebook.

:mod:`~nlos_repro.figures.model` (``01_model``: Fig. 1 and the model diagnostics),
:mod:`~nlos_repro.figures.localization` (``02_localization_filter``: Theorem 1 check,
Figs. 8-9), :mod:`~nlos_repro.figures.tracking` (``03_tracking_control``: Figs. 3-7) and
:mod:`~nlos_repro.figures.schematics` (``07_schematics``: the block diagram of Fig. 2).

Every function takes computed data, draws one figure and returns the
:class:`matplotlib.figure.Figure`.
"""

__all__ = ["model", "localization", "tracking", "schematics"]
