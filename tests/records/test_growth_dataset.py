"""growth.nc and spectra.nc: the free runs per window and the scans per mode, on dimensions.

The growth Dataset is checked against the free stage's own lists for the same run files (read
and analysed again here), against runs.nc's window bounds, and on toy rows; the spectra Dataset
against the simulator's known ripple mode and growth."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import washfit
from washfit.cli import main
from washfit.core.generation import manifest
from washfit.free.freeplow import analyze_free_run
from washfit.io import read_run
from washfit.records import growth

EXAMPLE = Path(__file__).resolve().parents[2] / "synthetic_data" / "example_campaign"
RUNS = [
    "FG-m0.25-v0.80-j20.tdms",
    "FG-m0.25-v1.20-j24.tdms",
    "FF-m0.25-v1.20-flat-1.tdms",
    "IF-M0.30-v0.60-k004.40.tdms",
]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """Two free_growth runs, a free_flat one and a stage run of the example, analysed."""
    camp = tmp_path_factory.mktemp("camp") / "c"
    camp.mkdir()
    for name in RUNS:
        shutil.copy(EXAMPLE / name, camp / name)
    out = tmp_path_factory.mktemp("out") / "out"
    assert main(["analyze", str(camp), "--out", str(out), "-q", "--no-report"]) == 0
    return out


def _free(name):
    return analyze_free_run(read_run(EXAMPLE / name))


def test_growth_nc_holds_the_free_stage_lists_on_the_window_coordinate(out):
    ds = xr.open_dataset(out / "growth.nc")  # xarray alone opens it
    runs = xr.open_dataset(out / "runs.nc")
    assert list(ds["run_id"].values) == list(runs["run_id"].values)
    for name in RUNS[:3]:
        truth = _free(name)
        rid = name.removesuffix(".tdms")
        g = ds.sel(run_id=rid)
        have = np.isfinite(g["amplitude"].values)
        # every window of the run, at its rotation n, with the free stage's value
        np.testing.assert_array_equal(g["window"].values[have], truth["amplitude_bed"])
        np.testing.assert_allclose(g["amplitude"].values[have], truth["amplitude"], rtol=1e-12)
        ang = np.isfinite(g["amplitude_angle"].values)
        np.testing.assert_allclose(
            g["amplitude_angle"].values[ang], truth["amplitude_angle"], rtol=1e-12
        )
        np.testing.assert_array_equal(g["window"].values[ang], truth["amplitude_angle_bed"])
        # the fitted window: exactly the windows between runs.nc's bounds
        lo, hi = truth["growth_window_first"], truth["growth_window_last"]
        inside = (g["window"].values >= lo) & (g["window"].values <= hi) & have
        np.testing.assert_array_equal(g["in_fit"].values.astype(bool), inside)
        assert inside.sum() >= 3
    flat = ds.sel(run_id=RUNS[2].removesuffix(".tdms"))
    truth = _free(RUNS[2])
    have = np.isfinite(flat["rms"].values)
    np.testing.assert_array_equal(flat["bed"].values[have], truth["rms_bed"])
    np.testing.assert_allclose(flat["rms"].values[have], truth["rms"], rtol=1e-12)
    stage = ds.sel(run_id=RUNS[3].removesuffix(".tdms"))  # a stage run: kept, all missing
    assert np.isnan(stage["amplitude"].values).all() and not stage["in_fit"].values.any()


def test_growth_variables_carry_cf_attributes_from_the_registry(out):
    ds = xr.open_dataset(out / "growth.nc")
    assert ds.attrs["Conventions"].startswith("CF-")
    for f in growth.FIELDS:
        assert ds[f.name].dims == ("run_id", f.dim)
        assert ds[f.name].attrs["units"] == f.units
        assert ds[f.name].attrs["long_name"] == f.long_name
    assert ds["window"].attrs["units"] == "1" and ds["window"].attrs["long_name"] == "rotation n"
    assert ds["in_fit"].attrs["flag_meanings"] == "outside inside"


def test_runs_keep_one_value_per_run_and_growth_nc_is_of_the_generation(out):
    cols = pd.read_csv(out / "runs.csv", nrows=0).columns
    assert not set(growth.list_fields()) & set(cols)
    runs = xr.open_dataset(out / "runs.nc")
    assert all(v.dtype != object or not str(v.values[0]).startswith("[") for v in runs.values())
    assert "growth.nc" in manifest(out)["files"]


def test_open_results_growth_draws_fig8_in_one_line(out):
    res = washfit.open_results(out)
    rid = RUNS[0].removesuffix(".tdms")
    line = res.growth.amplitude.sel(run_id=rid).plot(marker="o", yscale="log")[0]
    x, y = line.get_data()
    truth = _free(RUNS[0])
    np.testing.assert_allclose(x[np.isfinite(y)], truth["amplitude_bed"])
    assert line.axes.get_ylabel().startswith("|Z|") and "[m]" in line.axes.get_ylabel()


def test_growth_dataset_pads_runs_and_names_a_bad_list():
    rows = [
        {
            "amplitude_bed": [1.5, 2.5],
            "amplitude": [1e-3, None],
            "growth_window_first": 1.5,
            "growth_window_last": 1.5,
        },
        {
            "amplitude_bed": json.dumps([2.5, 3.5, 4.5]),
            "amplitude": json.dumps([1, 2, 3]),
            "rms_bed": [1, 2],
            "rms": [0.1, 0.2],
        },
        {},
    ]
    ds = growth.growth_dataset(rows, ["a", "b", "c"])
    assert list(ds["window"].values) == [1.5, 2.5, 3.5, 4.5]
    np.testing.assert_array_equal(
        ds["amplitude"].sel(run_id="a").values, [1e-3, np.nan, np.nan, np.nan]
    )
    np.testing.assert_array_equal(ds["amplitude"].sel(run_id="b").values, [np.nan, 1, 2, 3])
    assert ds["in_fit"].sel(run_id="a").values.tolist() == [True, False, False, False]
    assert not ds["in_fit"].sel(run_id="b").values.any()  # no window given: none marked
    np.testing.assert_array_equal(ds["rms"].sel(run_id="b").values, [0.1, 0.2])
    with pytest.raises(ValueError, match="run x: amplitude: 1 values for 2 positions"):
        growth.growth_dataset([{"amplitude_bed": [1.5, 2.5], "amplitude": [1.0]}], ["x"])


def test_spectra_nc_finds_the_simulated_ripple_mode_and_its_growth(tmp_path):
    from washfit.campaign.profiles import run_profiles
    from washfit.simulate.scans import ScanSeriesSpec, write_scan_campaign

    spec = ScanSeriesSpec(
        series="a",
        mode=9,
        sigma=0.05,
        amplitude0=2e-4,
        laps=(5, 10, 15),
        n_points=3000,
        unevenness=(),  # no fixed mode of the track: the ripple is the largest
    )
    write_scan_campaign(tmp_path / "in", [spec], seed=4)
    run_profiles([tmp_path / "in"], tmp_path / "out", report=False)
    sp = washfit.open_results(tmp_path / "out").spectra
    assert sp["amplitude"].attrs == {"units": "m", "long_name": "mode amplitude |A_j|"}
    assert list(sp["lap"].values) == [5, 10, 15]
    # the ripple's mode is the largest of the band, k_9 = 2 pi 9 / L
    band = sp.sel(mode=slice(3, 60))
    assert (band["amplitude"].idxmax("mode").values == 9).all()
    np.testing.assert_allclose(
        sp["k"].sel(mode=9).values, 2 * math.pi * 9 / spec.track_length, rtol=1e-12
    )
    # |A_9| grows as e^(sigma lap) from amplitude0 (roughness and noise are far below it)
    a = sp["amplitude"].sel(mode=9).values
    np.testing.assert_allclose(
        a, spec.amplitude0 * np.exp(spec.sigma * np.array([5, 10, 15])), rtol=0.1
    )
    assert np.polyfit([5, 10, 15], np.log(a), 1)[0] == pytest.approx(spec.sigma, abs=0.01)
    assert (sp["noise_floor"].values < 0.05 * a).all()
    assert sp["phase"].attrs["units"] == "rad"
    assert (np.abs(sp["phase"].values[np.isfinite(sp["phase"].values)]) <= math.pi).all()
