"""The fitted region: the (v, omega, <M>) of the runs the laws were fitted on, on designs whose
answer is known by construction."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from washfit.laws.region import fitted_region, format_factor

# A wedge: at every velocity the same wavenumbers k = 5..16 m-1, so omega = k v spans
# [5 v, 16 v]; <M> 0.3-1.0 kg measured at one velocity.
K = np.array([5.0, 8.0, 12.0, 16.0])


def _runs(velocities=(0.3, 0.5, 1.0), masses=(0.58,), k=K):
    rows = [
        {"velocity": v, "omega": kk * v, "plowed_mass": m}
        for v in velocities
        for m in masses
        for kk in k
    ]
    return pd.DataFrame(rows)


@pytest.fixture
def region():
    return fitted_region(_runs(masses=(0.3, 0.58, 1.0)), ["imposed_flat"])


def test_a_fitted_run_is_inside_and_the_ranges_are_the_runs(region):
    assert region.n_runs == 36 and region.scenes == ("imposed_flat",)
    assert region.velocity == (0.3, 1.0) and region.plowed_mass == (0.3, 1.0)
    assert region.omega == pytest.approx((1.5, 16.0))
    for v in (0.3, 0.5, 1.0):
        for kk in K:
            assert region.locate(v, kk * v, 0.58)["inside"]


def test_the_corners_a_box_calls_inside_are_outside(region):
    # The box [0.3, 1] x [1.5, 16] contains (0.3 m/s, 16 rad/s) and (1 m/s, 1.5 rad/s); neither
    # was measured: at 0.3 m/s omega reaches 4.8 rad/s, at 1 m/s it starts at 5 rad/s.
    hi = region.locate(0.3, 16.0, 0.58)
    assert not hi["inside"] and hi["omega"]["side"] == "above"
    assert hi["omega"]["range"] == pytest.approx([1.5, 4.8])
    assert hi["omega"]["factor"] == pytest.approx(16.0 / 4.8)
    lo = region.locate(1.0, 1.5, 0.58)
    assert not lo["inside"] and lo["omega"]["side"] == "below"
    assert lo["omega"]["factor"] == pytest.approx(1.5 / 5.0)
    # Between two fitted velocities the hull interpolates in ln v: omega = k v still inside.
    assert region.locate(0.7, 16.0 * 0.7, 0.58)["inside"]


def test_factors_above_and_below_in_every_dimension(region):
    r = region.locate(1.5, 12.0 * 1.5, 1.2 / 0.56)
    assert not r["inside"]
    assert (r["velocity"]["side"], r["velocity"]["factor"]) == ("above", pytest.approx(1.5))
    assert r["plowed_mass"]["factor"] == pytest.approx(1.2 / 0.56 / 1.0)
    # omega is judged at the nearest fitted velocity (1 m/s: 5-16 rad/s): 18 / 16.
    assert r["omega"]["factor"] == pytest.approx(18.0 / 16.0)
    assert "1.5x the highest 1 m/s" in r["reason"]
    below = region.locate(0.15, 0.15 * 8.0, 0.1)
    assert below["velocity"]["side"] == "below"
    assert below["velocity"]["factor"] == pytest.approx(0.5)
    assert below["plowed_mass"]["factor"] == pytest.approx(0.1 / 0.3)


def test_one_velocity_is_a_segment_and_one_run_a_point():
    seg = fitted_region(_runs(velocities=(0.5,)), ["imposed_flat"])
    assert seg.locate(0.5, 4.0, 0.58)["inside"]
    assert not seg.locate(0.5001, 4.0, 0.58)["inside"]
    assert seg.omega_range(0.5) == pytest.approx((2.5, 8.0))
    one = fitted_region(pd.DataFrame([{"velocity": 0.5, "omega": 4.0, "plowed_mass": 0.5}]), ["x"])
    assert one.locate(0.5, 4.0, 0.5)["inside"] and not one.locate(0.5, 4.1, 0.5)["inside"]


def test_no_usable_run_gives_no_region():
    bad = pd.DataFrame([{"velocity": np.nan, "omega": 1.0, "plowed_mass": 0.5}])
    assert fitted_region(bad, ["imposed_flat"]) is None
    assert fitted_region(bad.iloc[:0], ["imposed_flat"]) is None


def test_bad_prediction_values_are_refused(region):
    with pytest.raises(ValueError, match="omega"):
        region.locate(0.5, -1.0)


def test_hull_on_random_designs_agrees_with_brute_force():
    # Inside the hull <=> a convex combination of the runs' points: checked with a dense
    # sample of convex combinations (inside) and points pushed out along the hull's normals.
    rng = np.random.default_rng(1)
    for _ in range(20):
        n = rng.integers(3, 12)
        v = np.exp(rng.uniform(-1.5, 0.5, n))
        w = v * np.exp(rng.uniform(1.0, 3.0, n))
        reg = fitted_region(pd.DataFrame({"velocity": v, "omega": w, "plowed_mass": 0.5}), ["s"])
        pts = np.column_stack([np.log(v), np.log(w)])
        lam = rng.dirichlet(np.ones(n), size=50)
        for lv, lw in lam @ pts:
            assert reg.locate(math.exp(lv), math.exp(lw), 0.5)["inside"]
        c = pts.mean(axis=0)
        for lv, lw in reg.hull:
            out = c + 1.05 * (np.array([lv, lw]) - c)
            assert not reg.locate(math.exp(out[0]), math.exp(out[1]), 0.5)["inside"]


@pytest.mark.parametrize(
    "x, text", [(1.0017, "1.0017x"), (2.71, "2.7x"), (1.32, "1.3x"), (1.05, "1.05x"), (1.0, "1x")]
)
def test_a_factor_just_outside_never_prints_as_one(x, text):
    assert format_factor(x) == text


def _campaign_table():
    # imposed_flat H runs at v 0.3-1.0 m/s; rippled_horizontal G runs at 1.5 m/s, which enter
    # the region only when their G entered the fit.
    rows = []
    for v in (0.3, 0.5, 1.0):
        for kk in K:
            rows.append(
                dict(scene="imposed_flat", status="ok", velocity=v, plowed_mass=0.58,
                     omega=kk * v, H_re=-200.0, H_im=50.0, H_stderr=5.0)
            )  # fmt: skip
    for kk in K:
        rows.append(
            dict(scene="rippled_horizontal", status="ok", velocity=1.5, plowed_mass=1.0,
                 omega=kk * 1.5, G_re=600.0, G_im=10.0, G_stderr=9.0)
        )  # fmt: skip
    rows.append(dict(scene="imposed_flat", status="failed", velocity=3.0, plowed_mass=5.0,
                     omega=30.0, H_re=1.0, H_im=1.0, H_stderr=1.0))  # fmt: skip
    return pd.DataFrame(rows)


def test_the_region_holds_only_the_runs_that_entered_the_fit():
    from washfit.laws.region import region_of_fit

    table = _campaign_table()
    h_only = region_of_fit(table, {"method": {"G_runs_in_fit": False}})
    assert h_only.scenes == ("imposed_flat",) and h_only.n_runs == 12  # failed run left out
    assert h_only.velocity == (0.3, 1.0) and h_only.plowed_mass == (0.58, 0.58)
    with_g = region_of_fit(table, {"method": {"G_runs_in_fit": True}})
    assert with_g.scenes == ("imposed_flat", "rippled_horizontal") and with_g.n_runs == 16
    assert with_g.velocity == (0.3, 1.5) and with_g.plowed_mass == (0.58, 1.0)


def test_every_prediction_is_marked_and_the_power_law_counts_them():
    from washfit.laws.region import annotate

    region = fitted_region(_runs(masses=(0.3, 1.0)), ["imposed_flat"])
    mu = 0.5
    data = {
        "critical_velocity": [
            # inside: v 0.5, omega 8 * 0.5, <M> 0.2 / 0.5 = 0.4
            {"plow_mass": 0.2, "v_c": 0.5, "k_star": 8.0, "v_c_track": 0.5, "k_star_track": 8.0},
            # outside in omega only: k* 40 at 0.5 m/s is 20 rad/s, 2.5x the 8 rad/s there
            {"plow_mass": 0.3, "v_c": 0.5, "k_star": 40.0, "v_c_track": 0.5, "k_star_track": 8.0},
            {"plow_mass": 0.4, "v_c": None, "k_star": None},
        ],
        "fastest_modes": [{"plow_mass": 2.0, "velocity": 0.5, "k_star": 8.0, "k_star_track": 8.0}],
        "power_law": {"exponent": 0.3, "mass_range": [0.2, 0.3]},
    }
    annotate(data, region, mu)
    a, b, c = (e["campaign_validity"] for e in data["critical_velocity"])
    assert a["inside_campaign"] is True and a["track"]["inside_campaign"] is True
    assert b["inside_campaign"] is False and b["track"]["inside_campaign"] is True
    assert b["omega"]["factor"] == pytest.approx(2.5) and b["omega_star"] == pytest.approx(20.0)
    assert b["velocity"]["side"] == "inside" and b["plowed_mass"]["side"] == "inside"
    assert c["inside_campaign"] is None and c["campaign_reason"] == "no prediction"
    (f,) = data["fastest_modes"]
    fm = f["campaign_validity"]
    assert fm["inside_campaign"] is False and fm["plowed_mass"]["factor"] == pytest.approx(4.0)
    law = data["power_law"]
    assert law["inside_campaign"] is False and law["masses_outside"] == [0.3]
    assert data["campaign_range"] == {"velocity": [0.3, 1.0], "omega": [1.5, 16.0]}
    assert data["fitted_region"]["n_runs"] == 24


def test_without_fitted_laws_nothing_is_called_inside():
    from washfit.laws.region import annotate

    data = {"critical_velocity": [{"plow_mass": 0.2, "v_c": 0.5, "k_star": 8.0}]}
    annotate(data, None, 0.5)
    (e,) = data["critical_velocity"]
    assert e["campaign_validity"]["inside_campaign"] is None
    assert data["fitted_region"] is None and data["campaign_range"] is None
