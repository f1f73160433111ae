"""The tier object (washfit.core.tiers) and the run clock (washfit.demod.clock) the stages
receive."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from washfit.campaign.runner import analyze_campaign
from washfit.core.tiers import TIERS, Tier, TierError, resolve_tier
from washfit.demod import lockin as L
from washfit.demod.clock import RunClock
from washfit.demod.transfer import analyze_run
from washfit.laws.fit import fit_campaign


def test_resolve_tier_names_routes_and_rejects_unknown_names():
    fast, acc = resolve_tier("fast"), resolve_tier("accurate")
    assert TIERS == ("fast", "accurate")
    assert (fast.demodulation, fast.group_engine, fast.laws_route) == ("fast", "wls", "two_stage")
    assert (acc.demodulation, acc.group_engine, acc.laws_route) == ("accurate", "lmfit", "global")
    assert resolve_tier(acc) is acc and str(acc) == "accurate"
    for bad in ("turbo", None, "FAST", 3):
        with pytest.raises(TierError, match="unknown tier .*use one of fast, accurate"):
            resolve_tier(bad)
    assert issubclass(TierError, ValueError)  # callers that caught ValueError still do
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.name = "accurate"


@pytest.mark.parametrize("stage", ["lockin", "campaign"])
def test_every_stage_rejects_an_unknown_tier_with_the_same_error(stage, tmp_path):
    with pytest.raises(TierError, match="unknown tier 'turbo'"):
        if stage == "lockin":
            L.demodulate(np.zeros(100), 1.0, 0.1, tier="turbo")
        else:
            analyze_campaign(tmp_path / "nowhere", tmp_path / "out", tier="turbo")


@pytest.mark.parametrize("name", TIERS)
def test_a_tier_object_and_its_name_give_the_same_row(name, stage_run):
    ds = stage_run("imposed_flat", seed=3)
    by_name, by_object = analyze_run(ds, tier=name), analyze_run(ds, tier=resolve_tier(name))
    assert by_object["tier"] == name
    for key in ("H_re", "H_im", "H_stderr", "chi", "chi_stderr", "mean_lift"):
        assert by_object[key] == by_name[key]


def test_the_fit_route_follows_the_tier_object(stage_run):
    rows = [
        analyze_run(stage_run("imposed_flat", v=v, k=k, seed=i, duration=40.0), tier="fast")
        for i, (v, k) in enumerate((v, k) for v in (0.3, 0.6) for k in (8.0, 15.0, 30.0))
    ]
    runs = pd.DataFrame(rows)
    # A tier that demodulates fast but fits by the accurate routes takes the accurate fits.
    hybrid = Tier("hybrid", demodulation="fast", group_engine="lmfit", laws_route="global")
    fit = fit_campaign(runs, tier=hybrid, profile=False)
    assert fit.constants["tier"] == "hybrid"
    assert fit.constants["method"]["groups"] == "lmfit HModel"
    assert "global" in fit.fits and "constants_fast" not in fit.fits
    fast = fit_campaign(runs, tier="fast")
    assert fast.constants["method"]["groups"] == "closed-form WLS"
    assert "constants_fast" in fast.fits and "global" not in fast.fits


def test_fast_route_flags_a_lap_confusion_from_the_metadata_unless_it_is_the_signal():
    dt, w_lap = 2e-3, 2 * math.pi * 0.3 / 5.0
    n = round(4 * 2 * math.pi / w_lap / dt)  # four laps
    t = dt * np.arange(n)
    omega = 16 * w_lap
    x = np.cos(omega * t) + 0.01 * np.random.default_rng(0).standard_normal(n)
    plain = L.demodulate(x, omega, dt, tier="fast")
    laps = L.demodulate(x, omega, dt, tier="fast", lap_omega=w_lap)
    signal = L.demodulate(x, omega, dt, tier="fast", lap_omega=w_lap, signal_is_lap_harmonic=True)
    assert "confounded_lap_harmonic" not in plain.flags
    assert "confounded_lap_harmonic" in laps.flags
    assert "confounded_lap_harmonic" not in signal.flags
    # With the signal a lap harmonic, the lap lines are not left out of the noise estimate.
    assert signal.model["noise"] == plain.model["noise"] != laps.model["noise"]
    np.testing.assert_array_equal(signal.cov, plain.cov)
    assert abs(complex(laps.amplitude) - 1) < 1e-3


def test_run_clock_lap_harmonic_test():
    w_lap = 2 * math.pi * 0.3 / 5.0
    assert RunClock.is_lap_harmonic(7 * w_lap, w_lap)
    assert not RunClock.is_lap_harmonic(7.01 * w_lap, w_lap)
    assert not RunClock.is_lap_harmonic(7 * w_lap, None)
    t = 1.25 + 1e-3 * np.arange(10)
    clock = RunClock(
        t=t, dt=1e-3, omega=7 * w_lap, omega_nominal=7 * w_lap, lap_omega=w_lap, lap_signal=True
    )
    assert clock.t0 == 1.25 and clock.n_samples == 10 and clock.lap_harmonic == 7
    assert RunClock(t=t, dt=1e-3, omega=1.0, omega_nominal=1.0).lap_harmonic is None
