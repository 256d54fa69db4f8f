"""Results files of the teleoperation study.

:func:`write_results` is :func:`repro_core.results.write_results` with ``package`` and
``version`` set to this package, so every file says which package produced it; the schema
is in ``report/README.md``.
"""

from __future__ import annotations

from functools import partial

from repro_core import results as _results
from repro_core.results import read_results

from . import __version__

__all__ = ["write_results", "read_results"]

#: ``write_results(name, payload, *, headline=None, directory=None)``, stamped ``teleop_sanfis``.
write_results = partial(_results.write_results, package="teleop_sanfis", version=__version__)
