"""Left for tests/test_tiers.py alone, which imports it through sys.path (``from _lockin_data
import stage_run``) and is being moved by other work: every other test takes the ``stage_run``,
``ar1`` and ``ar1_white_equiv`` fixtures of tests/conftest.py, the same code. Delete this module
once test_tiers.py takes the ``stage_run`` fixture too.

Synthetic canonical run datasets and signals for the lock-in and transfer tests."""

from __future__ import annotations

import json

import numpy as np
import xarray as xr


def ar1(rng, n, a, sigma_e, shape=()):
    """AR(1) noise x_n = a x_{n-1} + e_n (stationary start); returns array shape + (n,)."""
    from scipy.signal import lfilter

    e = rng.standard_normal(shape + (n,)) * sigma_e
    e[..., 0] /= np.sqrt(1 - a * a)
    return lfilter([1.0], [1.0, -a], e, axis=-1)


def ar1_white_equiv(a, sigma_e, omega, dt):
    """White-noise variance with the same density at omega as AR(1) noise."""
    return sigma_e**2 / abs(1 - a * np.exp(-1j * omega * dt)) ** 2


def stage_run(
    scene="imposed_flat",
    H=-150 + 80j,
    chi=0.9,
    G=160 - 60j,
    v=0.3,
    k=20.0,
    fs=500.0,
    duration=60.0,
    amp=1e-3,
    phase=0.3,
    plowed_mass=0.58,
    mu=0.56,
    force_noise=0.02,
    height_noise=5e-7,
    drift=0.0,
    lap_amp=0.0,
    t0=1.25,
    track_length=5.0,
    seed=0,
    nan_frac=0.0,
):
    """A canonical dataset of a stage scene with known H (or G) and chi."""
    rng = np.random.default_rng(seed)
    n = round(duration * fs)
    t = t0 + np.arange(n) / fs
    omega = v * k
    ya = amp * np.exp(1j * phase)
    ph = np.exp(1j * omega * t)
    x = np.mod(v * (t - t0 - 0.7), track_length)
    lap = np.floor((v * (t - t0 - 0.7)) / track_length).astype(np.int32) + 1
    lapdist = lap_amp * (
        np.cos(2 * np.pi * x / track_length + 0.4) + 0.5 * np.sin(2 * 2 * np.pi * x / track_length)
    )
    drift_term = drift * (t - t[0]) / duration
    mean_lift = mu * plowed_mass * 9.81
    data = {}
    if scene == "imposed_flat":
        y = np.real(ya * ph)
        f = np.real(H * ya * ph)
        data["plow_height"] = y + height_noise * rng.standard_normal(n)
        data["bed_behind"] = np.real(chi * ya * ph) + 2e-6 * rng.standard_normal(n)
        data["bed_ahead"] = 2e-6 * rng.standard_normal(n)
    else:
        h = np.real(ya * ph)
        f = np.real(G * ya * ph)
        data["plow_height"] = np.zeros(n)
        data["bed_ahead"] = h + 2e-6 * rng.standard_normal(n)
    data["lift"] = (
        mean_lift + f + lapdist + drift_term + ar1(rng, n, 0.6, force_noise * np.sqrt(1 - 0.36))
    )
    if nan_frac:
        for name in ("bed_ahead", "bed_behind"):
            if name in data:
                m = rng.random(n) < nan_frac
                data[name][m] = np.nan
    units = {"lift": "N", "plow_height": "m", "bed_ahead": "m", "bed_behind": "m"}
    ds = xr.Dataset(
        {name: ("time", val, {"units": units[name]}) for name, val in data.items()},
        coords={
            "time": ("time", t, {"units": "s"}),
            "x": ("time", x, {"units": "m"}),
            "lap": ("time", lap),
        },
    )
    ds.attrs.update(
        run_id=f"{scene}_{seed}",
        campaign="test",
        scene=scene,
        velocity=v,
        track_length=track_length,
        plow_width=0.145,
        plow_angle=45.0,
        telemeter_front_offset=0.05,
        telemeter_rear_offset=0.05,
        sample_rate=fs,
        plowed_mass=plowed_mass,
        excitation_amplitude=amp,
        excitation_wavenumber=k,
        qc_flags=json.dumps([]),
        qc_masked_samples=0,
        qc_cropped_samples=0,
    )
    return ds
