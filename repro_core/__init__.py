"""What both reproductions share, and no paper mathematics.

:mod:`~repro_core.config` (frozen configurations, deviation records, validators),
:mod:`~repro_core.paths` (where everything lives), :mod:`~repro_core.results` (results
files: writer, reader, schema check), :mod:`~repro_core.stats` (Monte Carlo means and
intervals), :mod:`~repro_core.linsys` (PBH modes, grouping of identical matrices, the one
verification report of every LMI check) and :mod:`~repro_core.claims` (claim records, the
verdict vocabulary and the verdict rules).

Neither paper package imports the other; both import this one, and so does the report
builder.
"""

__version__ = "0.2.0"
