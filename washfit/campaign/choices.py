"""The campaign's option values (tiers, executors, --fail-on), importable without the runner.

``washfit analyze --help`` lists these choices: keeping them in a module that imports nothing
heavy lets the command line start without numpy, pandas, xarray or lmfit.
"""

from __future__ import annotations

from washfit.core.tiers import TIERS

__all__ = ["EXECUTORS", "FAIL_ON", "TIERS"]

#: Where the runs are analysed: in this process, in worker processes, on a dask cluster.
EXECUTORS = ("serial", "processes", "dask")

#: What makes ``washfit analyze`` exit 1: a failed run, a failed or warned run, nothing.
FAIL_ON = ("failed", "warn", "never")
