"""washfit.core.lazy_dask: reading a run and writing runs.nc import no dask; dask objects still
work."""

import subprocess
import sys

import pytest

SCRIPT = r"""
import sys
import numpy as np
import pandas as pd
from washfit.io import read_run
from washfit.records.results_xarray import write_runs_nc
ds = read_run(sys.argv[1])
write_runs_nc(sys.argv[2] + "/runs.nc", pd.DataFrame({"run_id": ["a"], "file": ["a.tdms"]}))
before = sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed"))
import dask.array as da
import xarray as xr
chunked = xr.DataArray(da.zeros(4, chunks=2), dims="x")
masked = xr.Variable("x", da.ma.masked_equal(da.arange(4.0, chunks=2), 1.0)).values
xr.Dataset({"v": chunked}).to_netcdf(sys.argv[2] + "/chunked.nc")
print(before, chunked.chunks, np.isnan(masked).tolist(), len(ds.data_vars) > 0)
"""


def test_reading_and_writing_import_no_dask_yet_dask_arrays_still_work(
    repo_root, example_campaign, tmp_path
):
    pytest.importorskip("dask.array")
    run = min(example_campaign.glob("*.tdms"))
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(run), str(tmp_path)],
        capture_output=True,
        text=True,
        check=True,
        cwd=repo_root,
    ).stdout.split("\n")[0]
    # No dask module before dask is imported; after, xarray sees chunks and unmasks a masked
    # dask array (its record of dask resolved then), and writes a chunked dataset.
    assert out == "[] ((2, 2),) [False, True, False, False] True"


def test_install_is_idempotent_and_keeps_xarrays_answers_once_dask_is_imported():
    pytest.importorskip("dask.array")
    import dask.array as da
    import xarray as xr
    from xarray.backends import locks

    from washfit.core import lazy_dask

    lazy_dask.install()
    patched = locks.get_dask_scheduler
    lazy_dask.install()
    assert locks.get_dask_scheduler is patched  # not wrapped twice
    assert locks.get_dask_scheduler() == "threaded"  # dask is imported: xarray's own answer
    assert xr.DataArray(da.ones(3, chunks=1)).chunks == ((1, 1, 1),)
