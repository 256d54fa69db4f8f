"""Figures of the teleoperation paper, all in one place.

* :mod:`teleop_sanfis.figures.teleop` -- the figures of notebook 04 drawn from computed runs
  and tables: Figs. 4-7 of the paper (coordination and wheel-angle errors) and the notebook's
  own (command and path, passivity, training curves, Monte Carlo, convergence bands);
* :mod:`teleop_sanfis.figures.schematics` -- the paper's schematics Figs. 1-3 (path
  following, control structure, SANFIS network), drawn from the code objects (notebook 07).

The submodules import matplotlib; this package imports neither of them.
"""
