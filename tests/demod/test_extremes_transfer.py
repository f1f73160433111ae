"""Transfer functions (washfit.demod.transfer.analyze_run) at the extremes: the exact value, a
flagged row, or a failed row with its reason; never a silent NaN or inf.

Already covered in tests/demod/test_transfer.py (not repeated): no signal in the denominator
(|Y| -> 0, a failed row), bad runs (missing variables and properties), an excitation on a lap
harmonic. This module adds χ -> 1 and χ -> 0, ω -> 0 and v = 0, ω near Nyquist, tiny heights
under a large mean lift, the lift scaled by 10^±6, heights scaled by 10^-6, plowed masses from
1 g to 100 kg and float32 channels, each on a canonical dataset built here with known H and χ.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from washfit.demod.transfer import analyze_run

TIERS = ("fast", "accurate")
L = 5.0
H0 = -150.0 + 80.0j
G_ = 9.81


def stage_dataset(
    H=H0,
    chi=0.9,
    v=0.3,
    j=16.5,
    fs=200.0,
    laps=3,
    A=1e-3,
    mass=0.58,
    mu=0.56,
    offset=None,
    force_noise=0.01,
    height_noise=1e-6,
    lift_scale=1.0,
    seed=0,
    dtype=np.float64,
    bed_behind=True,
):
    """An imposed_flat canonical dataset: y = Re(A e^{i(ωt + 0.3)}),
    lift = μ g M + Re(H Y e^{iωt})."""
    rng = np.random.default_rng(seed)
    k = 2 * math.pi * j / L
    n = round(laps * L / v * fs)
    t = np.arange(n) / fs
    w = v * k
    ph = np.exp(1j * np.remainder(w * t, 2 * math.pi))
    Y = A * np.exp(0.3j)
    mean = mu * G_ * mass if offset is None else offset
    data = {
        "plow_height": np.real(Y * ph) + height_noise * rng.standard_normal(n),
        "bed_ahead": height_noise * rng.standard_normal(n),
        "lift": lift_scale * (mean + np.real(H * Y * ph) + force_noise * rng.standard_normal(n)),
    }
    if bed_behind:
        data["bed_behind"] = np.real(chi * Y * ph) + height_noise * rng.standard_normal(n)
    ds = xr.Dataset(
        {name: ("time", a.astype(dtype)) for name, a in data.items()},
        coords={"time": t, "x": ("time", np.mod(1.0 + v * t, L))},
    )
    ds.attrs.update(
        scene="imposed_flat",
        velocity=float(v),
        excitation_wavenumber=float(k),
        track_length=L,
        plowed_mass=float(mass),
        run_id=f"X-{seed}",
        qc_flags="[]",
    )
    return ds


def assert_no_silent_inf_or_nan(row):
    """A failed row says why; any other row has no inf anywhere and finite stage results."""
    if row["status"] == "failed":
        assert row["reason"]
    else:
        for key, value in row.items():
            if isinstance(value, float):
                assert not math.isinf(value), (key, value, row["reason"])
        for key in ("H_re", "H_im", "H_stderr", "chi", "chi_stderr", "mean_lift", "snr"):
            assert math.isfinite(row[key]), (key, row[key])


def z(row, value, key="H"):
    return abs(complex(row[f"{key}_re"], row[f"{key}_im"]) - value) / row[f"{key}_stderr"]


# (case, dataset keywords, expected: "H" exact within errors / "failed" with a reason match)
CASES = [
    ("chi_to_1", dict(chi=1.0), "ok"),
    ("chi_1e-3", dict(chi=1e-3), "ok"),
    ("omega_near_nyquist", dict(j=1500.5), "ok"),  # 0.9 of Nyquist at 200 Hz, between lap harmonics
    (
        "tiny_heights_large_mean_lift",
        dict(A=1e-9, height_noise=1e-15, force_noise=1e-9, offset=1e3),
        "ok",
    ),
    ("lift_scaled_1e6", dict(lift_scale=1e6), "ok"),
    ("lift_scaled_1e-6", dict(lift_scale=1e-6), "ok"),
    ("heights_scaled_1e-6", dict(A=1e-9, height_noise=1e-12, force_noise=1e-8), "ok"),
    ("mass_1g", dict(mass=1e-3), "ok"),
    ("mass_100kg", dict(mass=100.0), "ok"),
    ("float32_channels", dict(dtype=np.float32), "ok"),
    ("omega_to_0", dict(v=1e-4, laps=0.001), "period"),
    ("v_zero", dict(v=0.0, laps=None), "positive"),
]


def _build(kw):
    kw = dict(kw)
    if kw.get("laps", 3) is None:  # v = 0: a 50 s record at rest
        kw.pop("laps")
        ds = stage_dataset(**dict(kw, v=0.3))
        ds.attrs["velocity"] = 0.0
        return ds
    return stage_dataset(**kw)


@pytest.mark.parametrize("tier", TIERS)
@pytest.mark.parametrize("case,kw,expect", CASES, ids=[c[0] for c in CASES])
def test_transfer_extremes(tier, case, kw, expect):
    ds = _build(kw)
    row = analyze_run(ds, tier=tier)
    assert_no_silent_inf_or_nan(row)
    if expect != "ok":
        assert row["status"] == "failed" and expect in row["reason"], row["reason"]
        return
    assert row["status"] in ("ok", "warn"), row["reason"]
    scale = kw.get("lift_scale", 1.0)
    assert z(row, H0 * scale) < 5, (row["H_re"], row["H_im"], row["H_stderr"])
    chi = kw.get("chi", 0.9)
    assert abs(row["chi"] - chi) < 5 * row["chi_stderr"] + 1e-12
    mass, mu = kw.get("mass", 0.58), 0.56
    expected_mean = kw.get("offset", mu * G_ * mass) * scale
    assert abs(row["mean_lift"] - expected_mean) < 5 * row["mean_lift_stderr"] + 1e-12 * abs(
        expected_mean
    )
    if "offset" not in kw:
        assert row["mu"] == pytest.approx(
            mu * scale, rel=1e-3 + 5 * row["mean_lift_stderr"] / expected_mean
        )


@pytest.mark.parametrize("tier", TIERS)
def test_scaled_lift_scales_H_and_its_error_exactly(tier):
    ref = analyze_run(stage_dataset(seed=3), tier=tier)
    for lam in (1e-6, 1e6):
        r = analyze_run(stage_dataset(seed=3, lift_scale=lam), tier=tier)
        for key in ("H_re", "H_im", "H_stderr", "mean_lift"):
            assert r[key] == pytest.approx(lam * ref[key], rel=1e-8), key
        assert r["chi"] == ref["chi"] and r["nuisance"] == ref["nuisance"]


@pytest.mark.parametrize("tier", TIERS)
def test_chi_to_zero_is_a_measured_zero_with_finite_errors(tier):
    # The plowed bed shows no imprint: χ = 0 within its error, and a phase whose error says it
    # is unknown (finite), never an infinity.
    row = analyze_run(stage_dataset(chi=0.0, seed=5), tier=tier)
    assert_no_silent_inf_or_nan(row)
    assert row["chi"] < 5 * row["chi_stderr"]
    assert math.isfinite(row["chi_phase_stderr"]) and row["chi_phase_stderr"] > 0.1


@pytest.mark.parametrize("tier", TIERS)
def test_exactly_zero_imprint_gives_no_infinity(tier):
    row = analyze_run(stage_dataset(chi=0.0, height_noise=0.0, seed=6), tier=tier)
    assert_no_silent_inf_or_nan(row)
