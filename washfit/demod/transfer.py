"""Per-run transfer functions: H = F/Y, G = F/H_{n-1}, the imprint ratio χ, mean lift and μ.

:func:`analyze_run` takes one canonical run dataset (:func:`washfit.io.read_run`) and returns one
row of ``runs.csv`` (a dict, keys in :data:`ROW_KEYS` plus extras). The amplitudes come from
:mod:`washfit.demod.lockin` at ω = v k (from the run's properties); every ratio is formed from a
*joint* demodulation of its two channels (one design, one noise estimate), so its error is
propagated with the channels' cross-covariance:

    δR = (δN − R δD) / D,   E|δR|² = (Γ_NN + |R|² Γ_DD − 2 Re(R* Γ_ND)) / |D|²,

and the row holds the per-component standard error √(E|δR|²/2) (circular errors, docs/contract.md)
and the degrees of freedom ν of the noise estimate it comes from (``H_stderr_dof``,
``G_stderr_dof``, ``chi_stderr_dof``: :attr:`washfit.demod.lockin.LockinResult.noise_dof`, the same
for any combination of the jointly demodulated channels). The error itself is the lock-in's
estimate, s² with E[s²] ≈ σ²; the random-effects pools of ``washfit.stats.meta`` take ν into account
(s² ν/(ν − 2)). With ν degrees of freedom the normalised error z = δR/s has t_ν tails, so its RMS is
√(ν/(ν − 2)) rather than 1 (1.03 at ν = 40). A run whose ω lies within ten bins of a lap harmonic
has fewer degrees of freedom (the lap lines are left out of the noise bins), so its s² is the
less certain.

Scenes: ``imposed_flat`` (H = lift/plow_height, χ = bed_behind/plow_height, mean lift, μ),
``rippled_horizontal`` (G = lift/bed_ahead, mean lift, μ), ``free_growth`` and ``free_flat``
(delegated to :func:`washfit.free.freeplow.analyze_free_run`).

A ripple shaped on the circular track is itself a lap harmonic (k = 2πj/L): its harmonic is
the signal, not a nuisance, and a lap-periodic force disturbance at that same harmonic cannot be
told apart from the response. When the neighbouring harmonics j ± 1 show a significant
disturbance, its estimated size is added to G's error (extra ``lap_disturbance_stderr``) and the
run is flagged ``lap_disturbance_at_signal``.
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.errors import DemodulationError
from washfit.core.glossary import G as GRAVITY
from washfit.core.qc import qc_flags, split_notes
from washfit.core.tiers import resolve_tier
from washfit.demod import lockin
from washfit.demod.clock import RunClock
from washfit.records import schema

__all__ = ["ROW_KEYS", "WARN_FLAGS", "analyze_run", "ratio", "rows_to_dataset"]

#: Keys of every row (runs.csv columns, docs/contract.md); missing values are NaN or "".
ROW_KEYS = [
    "run_id",
    "scene",
    "status",
    "reason",
    "flags",
    "notes",
    "velocity",
    "plowed_mass",
    "plow_mass",
    "wavenumber",
    "omega",
    "n_periods",
    "H_re",
    "H_im",
    "H_stderr",
    "H_stderr_dof",
    "G_re",
    "G_im",
    "G_stderr",
    "G_stderr_dof",
    "chi",
    "chi_stderr",
    "chi_stderr_dof",
    "chi_phase",
    "chi_phase_stderr",
    "mean_lift",
    "mu",
    "snr",
    "sigma",
    "sigma_stderr",
    "k_dominant",
    "growth",
]
_TEXT_KEYS = {"run_id", "scene", "status", "reason", "flags", "notes", "growth"}

#: Flags that make a run's status "warn".
WARN_FLAGS = {
    "few_periods": f"fewer than {int(lockin.FEW_PERIODS)} periods of the excitation",
    "confounded_lap_harmonic": "the excitation lies within the frequency resolution of a lap "
    "harmonic (the two cannot be told apart in one run)",
    "white_noise_stderr": "noise density near omega not measurable: white-noise errors",
    "cropped": "the raw file was truncated and cropped",
    "no_bed_behind": "no rear telemeter: chi not measured",
    "chi_phase_undefined": "chi is exactly 0: its phase is undefined (chi_phase NaN)",
    "lap_disturbance_at_signal": "the track's lap disturbance at the ripple's own lap harmonic "
    "cannot be separated from the response: its size, from the "
    "neighbouring harmonics, is in G's error",
}


def ratio(result, num=0, den=1):
    """Complex ratio of two jointly demodulated channels with its propagated error.

    Parameters
    ----------
    result : washfit.demod.lockin.LockinResult
        Joint demodulation of (at least) the two channels.
    num : int, default 0
        Flat index of the numerator channel.
    den : int, default 1
        Flat index of the denominator channel.

    Returns
    -------
    value : complex
        N / D. [num unit / den unit]
    stderr : float
        Per-component standard error, from the full covariance of N and D. [num unit / den unit]

    Raises
    ------
    DemodulationError
        When the denominator has no signal at ω (SNR below
        :data:`washfit.demod.lockin.NO_SIGNAL_SNR`), so that the ratio would be noise divided
        by noise.
    """
    amp = np.ravel(result.amplitude)
    n, d = complex(amp[num]), complex(amp[den])
    snr_d = float(np.ravel(result.snr)[den])
    if not (snr_d >= lockin.NO_SIGNAL_SNR):
        raise DemodulationError(
            f"the denominator channel has no signal at omega = {result.omega:.6g} rad/s "
            f"(|D| = {abs(d):.3g}, SNR {snr_d:.3g} < {lockin.NO_SIGNAL_SNR:g})"
        )
    r = n / d
    g = result.cov
    var = (
        g[num, num].real + abs(r) ** 2 * g[den, den].real - 2.0 * (np.conj(r) * g[num, den]).real
    ) / abs(d) ** 2
    return r, math.sqrt(max(var, 0.0) / 2.0)


def _empty_row(ds):
    row = {k: ("" if k in _TEXT_KEYS else math.nan) for k in ROW_KEYS}
    a = ds.attrs
    row["run_id"] = str(a.get("run_id", ""))
    row["scene"] = str(a.get("scene", ""))
    for key, name in (
        ("velocity", "velocity"),
        ("plowed_mass", "plowed_mass"),
        ("plow_mass", "plow_mass"),
        ("excitation_wavenumber", "wavenumber"),
    ):
        try:
            row[name] = float(a[key])
        except (KeyError, TypeError, ValueError):
            pass
    return row


def _finish(row, flags, failure=None):
    for key, value in row.items():
        if isinstance(value, np.generic):
            row[key] = value.item()  # plain Python numbers in the row (JSON, CSV)
    flags, notes = split_notes(flags)
    row["flags"], row["notes"] = ";".join(flags), ";".join(notes)
    if failure:
        row["status"], row["reason"] = "failed", failure
        return row
    warn = [WARN_FLAGS[f] for f in flags if f in WARN_FLAGS]
    warn += [
        f"no signal at omega in {f[len('no_signal_') :]}"
        for f in flags
        if f.startswith("no_signal_")
    ]
    row["status"] = "warn" if warn else "ok"
    row["reason"] = "; ".join(warn)
    return row


def _prop(ds, key, run):
    try:
        value = float(ds.attrs[key])
    except KeyError:
        raise DemodulationError(f"run {run}: property {key!r} is missing") from None
    except (TypeError, ValueError):
        raise DemodulationError(f"run {run}: property {key!r} is not a number") from None
    if not math.isfinite(value):
        raise DemodulationError(f"run {run}: property {key!r} is not finite")
    return value


def _time_axis(ds, run):
    t = np.asarray(ds["time"].values, dtype=np.float64)
    if t.size < 2:
        raise DemodulationError(f"run {run}: the record has {t.size} sample(s)")
    dt = (t[-1] - t[0]) / (t.size - 1)
    return t, dt


def _joint(ds, names, clock, tier, lap_signal=False):
    """Joint demodulation of channels `names` on the run's clock by the tier's route."""
    x = np.stack([np.asarray(ds[n].values, dtype=np.float64) for n in names])
    return lockin.demodulate(
        x,
        clock.omega,
        clock.dt,
        t0=clock.t0,
        tier=tier,
        lap_phase=clock.lap_phase,
        lap_omega=clock.lap_omega,
        signal_is_lap_harmonic=lap_signal,
    )


def _channel_flags(res, names):
    flags = [f for f in res.flags if f != "no_signal"]
    for name, s in zip(names, np.ravel(res.snr)):
        if np.isfinite(s) and s < lockin.NO_SIGNAL_SNR:
            flags.append(f"no_signal_{name}")
    return flags


#: Mean of |F - G h|² / its noise over the neighbouring lap harmonics above which the track's
#: disturbance counts as detected (P ≈ 0.017 for noise alone: the mean of two Exp(1)).
DISTURBANCE_THRESHOLD = 3.0


def _disturbance(neighbours, g, bed):
    """Per-component error of G from the track's lap disturbance at the ripple's own harmonic.

    A ripple shaped on the circular track is the lap harmonic j0 of the bed, so a lap-periodic
    force disturbance at j0 adds to f_l exactly like the response and no fit can separate them
    in one run. Its size is estimated from the neighbouring harmonics j0 ± 1: the lift's lap
    content there that the bed's own content (times G) does not explain, less its noise, and only
    when it is significant (:data:`DISTURBANCE_THRESHOLD`).

    Parameters
    ----------
    neighbours : list of (complex, complex, numpy.ndarray)
        Lift and bed amplitudes at each neighbour and their 2 × 2 circular covariance.
    g : complex
        G at the ripple. [N m-1]
    bed : float
        |h| of the ripple. [m]
    """
    if not neighbours or bed == 0:
        return 0.0
    power, noise = [], []
    for f, h, c in neighbours:
        power.append(abs(f - g * h) ** 2)
        noise.append(
            max(c[0, 0].real + abs(g) ** 2 * c[1, 1].real - 2 * (np.conj(g) * c[0, 1]).real, 0.0)
        )
    power, noise = np.array(power), np.array(noise)
    if not np.all(noise > 0) or np.mean(power / noise) < DISTURBANCE_THRESHOLD:
        return 0.0
    return math.sqrt(max(float(np.mean(power - noise)), 0.0) / 2.0) / bed


def _disturbance_at_signal(res, g, j0):
    """:func:`_disturbance` from the accurate tier's fitted lap harmonics j0 ± 1."""
    amps = res.model.get("lap_amplitudes", {})
    covs = res.model.get("lap_covariance", {})
    # A neighbour the criterion left out is below detection: it adds nothing.
    neighbours = [
        (complex(amps[j][0]), complex(amps[j][1]), covs[j]) for j in (j0 - 1, j0 + 1) if j in amps
    ]
    return _disturbance(neighbours, g, abs(complex(np.ravel(res.amplitude)[1])))


def _disturbance_fast(ds, names, g, clock, res):
    """:func:`_disturbance` from fast demodulations at the lap harmonics j0 ± 1."""
    j0, lap_omega, dt, t0 = clock.lap_harmonic, clock.lap_omega, clock.dt, clock.t0
    x = np.stack([np.asarray(ds[n].values, dtype=np.float64) for n in names])
    # Whole laps (every lap harmonic orthogonal to every other), the ripple itself taken out
    # (so that it does not leak into the neighbours' batch-means segments).
    laps = math.floor(x.shape[1] * dt * lap_omega / (2 * math.pi) + 1e-9)
    if laps < 1:
        return 0.0
    n = min(x.shape[1], round(laps * 2 * math.pi / (lap_omega * dt)))
    t = t0 + dt * np.arange(n)
    amp = np.ravel(res.amplitude)
    ripple = np.exp(1j * np.remainder(j0 * lap_omega * t, 2 * math.pi))
    x = x[:, :n] - np.real(amp[:, None] * ripple)
    neighbours = []
    for j in (j0 - 1, j0 + 1):
        if j < 1:
            continue
        try:
            r = lockin.demodulate_fast(x, j * lap_omega, dt, t0=t0, whole_periods=False)
        except DemodulationError:
            continue
        f, h = np.ravel(r.amplitude)
        neighbours.append((complex(f), complex(h), r.cov))
    return _disturbance(neighbours, g, abs(complex(amp[1])))


def _mean_lift(ds, res, clock):
    """Mean lift over the whole periods used, with a prewhitened batch-means standard error."""
    omega, t = clock.omega, clock.t
    n_use = lockin.whole_period_samples(t.size, omega, clock.dt)[0]
    f = np.asarray(ds["lift"].values[:n_use], dtype=np.float64)
    amp = complex(np.ravel(res.amplitude)[0])
    r = f - np.real(amp * np.exp(1j * np.remainder(omega * t[:n_use], 2 * math.pi)))
    r = r[np.isfinite(r)]
    mean = float(r.mean())
    return mean, _mean_stderr(r - mean)


#: Batches of the mean's error estimate (15 degrees of freedom). [1]
_MEAN_BATCHES = 16
#: Largest prewhitening coefficient (1/(1 - a) stays below 100). [1]
_MAX_AR = 0.99


def _mean_stderr(d):
    """Standard error of the mean of a correlated residual `d` (mean 0): prewhitened batch means.

    The granular force noise is low-pass (a correlation time of ~0.16 s at the simulator's 1 Hz
    corner): plain batch means of a 10 s record are four correlation times long, and their
    scatter misses the correlation between neighbouring batches, so it underestimates the
    error. The residual is prewhitened,
    w_t = d_t − a d_{t−1} with a = γ(2)/γ(1) (AR(1) noise plus white noise, the electronic one,
    has autocovariances γ(l) ∝ a^l for l >= 1, so the ratio is right where the lag-1
    autocorrelation is not), its batch means taken, and the variance scaled back by
    1/(1 − a)² (Andrews & Monahan 1992). The batch means give the variance from ν = 15 degrees
    of freedom, so e/ŝ has t_ν tails and E[e²/ŝ²] = ν/(ν − 2): the error returned is ŝ
    √(ν/(ν − 2)), whose square is the mean squared error (per-run RMS z 1), as the random-effects
    pool of the runs' μ assumes of a known variance (with ŝ alone REML would read the t tails as
    a run-to-run spread of sand-free runs).
    """
    n = d.size
    if n < 2 * _MEAN_BATCHES + 3:
        return math.nan if n < 2 else float(d.std(ddof=1) / math.sqrt(n))
    g1, g2 = float(d[1:] @ d[:-1]), float(d[2:] @ d[:-2])
    a = min(max(g2 / g1, 0.0), _MAX_AR) if g1 > 0 else 0.0
    w = d[1:] - a * d[:-1]
    means = np.array([s.mean() for s in np.array_split(w, _MEAN_BATCHES)])
    dof = means.size - 1
    return float(means.std(ddof=1) / math.sqrt(means.size) / (1 - a) * math.sqrt(dof / (dof - 2)))


def analyze_run(ds, tier="accurate", refine=False):
    """Transfer functions of one run: a row of ``runs.csv``.

    Parameters
    ----------
    ds : xarray.Dataset
        Canonical run dataset (data_schema/run_dataset.schema.json): ``time`` coordinate [s], ``x``
        [m], variables ``lift`` [N], ``plow_height`` [m], ``bed_ahead`` / ``bed_behind`` [m]; attrs
        ``scene``, ``velocity``, ``excitation_wavenumber``, ``track_length``, ``plowed_mass`` ...
    tier : str or washfit.core.tiers.Tier, default "accurate"
        ``"fast"`` or ``"accurate"``: its demodulation route (:mod:`washfit.demod.lockin`). [-]
    refine : bool, default False
        Refine ω from the reference channel (plow_height or bed_ahead) instead of v k.

    Returns
    -------
    dict
        Keys :data:`ROW_KEYS` (H_* for imposed_flat, G_* for rippled_horizontal, chi* for
        imposed_flat, sigma/k_dominant/growth for free scenes) plus extras: ``tier``, ``nuisance``
        (the accurate tier's terms), ``snr_reference``, ``mean_lift_stderr``, ``mu_stderr``,
        ``F_re``/``F_im``/``F_stderr`` (lift amplitude [N]), ``ref_re``/``ref_im``/``ref_stderr``
        (the denominator's amplitude [m]), ``omega_nominal``. ``status`` is "failed" (with the
        reason) when the run cannot be demodulated, "warn" when a flag says its numbers need care.

    Raises
    ------
    washfit.core.tiers.TierError
        When `tier` is unknown. Problems of the run itself give a "failed" row instead.
    """
    tier = resolve_tier(tier)
    row = _empty_row(ds)
    row["tier"] = tier.name
    scene = row["scene"]
    # Every QC flag of the loader goes into the row (the report's per-run quality shows them);
    # only those in WARN_FLAGS change the status.
    flags = qc_flags(ds)
    route = schema.scene(scene).route if scene in schema.scene_names() else None
    if route == "freeplow":
        try:
            from washfit.free.freeplow import analyze_free_run
        except ModuleNotFoundError as exc:
            if exc.name not in ("washfit.free.freeplow",):
                raise
            return _finish(row, flags, "free-plow analysis not available")
        out = dict(analyze_free_run(ds))
        merged = {**row, **out}
        kept, notes = split_notes(
            set(flags) | set(filter(None, str(out.get("flags", "")).split(";")))
        )
        merged["flags"], merged["notes"] = ";".join(kept), ";".join(notes)
        if not merged.get("status"):
            merged["status"] = "ok"
        return merged
    if route != "transfer":
        return _finish(row, flags, f"unknown scene {scene!r}")
    run = row["run_id"] or ds.attrs.get("source_file", "?")
    try:
        return _analyze_stage(ds, row, flags, scene, tier, refine, run)
    except DemodulationError as exc:
        return _finish(row, flags, str(exc))


def _run_clock(ds, scene, ref, refine, run):
    """The run's :class:`~washfit.demod.clock.RunClock` from its time axis and properties."""
    v = _prop(ds, "velocity", run)
    k = _prop(ds, "excitation_wavenumber", run)
    t, dt = _time_axis(ds, run)
    omega = nominal = v * k
    for name in ("lift", ref):
        if name not in ds:
            raise DemodulationError(f"run {run}: variable {name!r} is missing (scene {scene})")
    if refine:
        omega = lockin.refine_omega(np.asarray(ds[ref].values, dtype=np.float64), omega, dt)
    lap_phase = lap_omega = None
    if "x" in ds.coords and "track_length" in ds.attrs:
        length = _prop(ds, "track_length", run)
        lap_phase = 2.0 * math.pi * np.asarray(ds["x"].values, dtype=np.float64) / length
        lap_omega = 2.0 * math.pi * v / length
    # A ripple shaped on the circular track repeats every lap: k = 2πj/L is its lap harmonic.
    # a ripple shaped on the track (G's reference) repeats every lap (scenes.json ratios)
    lap_signal = "G" in schema.scene(scene).ratios and RunClock.is_lap_harmonic(omega, lap_omega)
    return RunClock(
        t=t,
        dt=dt,
        omega=omega,
        omega_nominal=nominal,
        lap_phase=lap_phase,
        lap_omega=lap_omega,
        lap_signal=lap_signal,
    )


def _analyze_stage(ds, row, flags, scene, tier, refine, run):
    sc = schema.scene(scene)
    ref = sc.reference
    key = "H" if "H" in sc.ratios else "G"  # the ratio against the reference (scenes.json)
    clock = _run_clock(ds, scene, ref, refine, run)
    row["omega_nominal"], row["omega"] = clock.omega_nominal, clock.omega
    names = ["lift", ref]
    res = _joint(ds, names, clock, tier, clock.lap_signal)
    flags += _channel_flags(res, names)
    row["n_periods"] = res.n_periods
    row["nuisance"] = ",".join(res.model.get("terms", []))
    amp, err, snr = np.ravel(res.amplitude), np.ravel(res.stderr), np.ravel(res.snr)
    row.update(
        F_re=amp[0].real,
        F_im=amp[0].imag,
        F_stderr=err[0],
        snr=snr[0],
        ref_re=amp[1].real,
        ref_im=amp[1].imag,
        ref_stderr=err[1],
        snr_reference=snr[1],
    )
    if "unidentifiable" in res.flags:
        # The lock-in's inf stderr means "no estimate": the row says so with NaN and the
        # reason, never a silent inf in runs.csv.
        row["F_stderr"] = row["ref_stderr"] = math.nan
        return _finish(
            row,
            flags,
            "the excitation cannot be told apart from a lap harmonic in this run (unidentifiable)",
        )
    value, stderr = ratio(res)
    dof = res.noise_dof
    if clock.lap_signal:
        stderr, dof = _with_lap_disturbance(
            ds, names, value, stderr, dof, clock, tier, res, row, flags
        )
    row[f"{key}_re"], row[f"{key}_im"], row[f"{key}_stderr"] = value.real, value.imag, stderr
    row[f"{key}_stderr_dof"] = dof
    _lift_and_mu(ds, res, clock, row)
    if "chi" in sc.ratios:
        _imprint(ds, clock, tier, row, flags)
    return _finish(row, flags)


#: Degrees of freedom of the lap disturbance's size: two neighbouring harmonics, complex. [1]
_DISTURBANCE_DOF = 4.0


def _with_lap_disturbance(ds, names, value, stderr, dof, clock, tier, res, row, flags):
    """G's stderr with the track's lap disturbance at the ripple's own harmonic added.

    Returns the stderr and its degrees of freedom: Welch–Satterthwaite's for the sum of the two
    estimated variances (Satterthwaite 1946), the disturbance's from its two neighbours.
    """
    if tier.demodulation == "accurate":
        extra = _disturbance_at_signal(res, value, clock.lap_harmonic)
    else:
        extra = _disturbance_fast(ds, names, value, clock, res)
    row["lap_disturbance_stderr"] = extra
    if extra > 0.3 * stderr:  # it changes the error bar by more than ~5 %
        flags.append("lap_disturbance_at_signal")
    if extra > 0:
        a, b = stderr**2, extra**2
        dof = (a + b) ** 2 / (a**2 / dof + b**2 / _DISTURBANCE_DOF)
    return math.hypot(stderr, extra), dof


def _lift_and_mu(ds, res, clock, row):
    """Mean lift over the whole periods used and μ = ⟨f_l⟩ / (⟨M⟩ g) into the row."""
    mean, mean_err = _mean_lift(ds, res, clock)
    row["mean_lift"], row["mean_lift_stderr"] = mean, mean_err
    mass = ds.attrs.get("plowed_mass")
    if isinstance(mass, (int, float, np.number)) and mass > 0:
        row["mu"] = mean / (float(mass) * GRAVITY)
        row["mu_stderr"] = mean_err / (float(mass) * GRAVITY)


def _imprint(ds, clock, tier, row, flags):
    """χ = bed_behind / plow_height (imposed_flat) and its phase into the row."""
    if "bed_behind" not in ds:
        flags.append("no_bed_behind")
        return
    names = ["bed_behind", "plow_height"]
    rc = _joint(ds, names, clock, tier)
    flags += [f for f in _channel_flags(rc, names) if f != "no_signal_bed_behind"]
    if "unidentifiable" in rc.flags:
        return
    chi, chi_err = ratio(rc)
    row["chi"] = abs(chi)
    row["chi_stderr"] = chi_err
    row["chi_stderr_dof"] = rc.noise_dof  # chi_phase_stderr's too (the same estimate)
    if abs(chi) > 0:
        row["chi_phase"] = math.atan2(chi.imag, chi.real)
        row["chi_phase_stderr"] = chi_err / abs(chi)
    else:
        # No imprint at all (e.g. a noiseless rear telemeter): the phase of 0 is
        # undefined, not 0 ± inf.
        row["chi_phase"] = row["chi_phase_stderr"] = math.nan
        flags.append("chi_phase_undefined")
    row["chi_re"], row["chi_im"] = chi.real, chi.imag


def rows_to_dataset(rows):
    """Per-run results as an xarray Dataset with dimension ``run`` (for netCDF on disk).

    Parameters
    ----------
    rows : list of dict
        Rows from :func:`analyze_run`.

    Returns
    -------
    xarray.Dataset
        One variable per key, dimension ``run`` (indexed by run_id); text columns as strings,
        units from the glossary where the key is a glossary name.

    Raises
    ------
    ValueError
        When `rows` is empty.
    """
    import pandas as pd

    from washfit.core.glossary import SYMBOLS

    if not rows:
        raise ValueError("rows_to_dataset: no rows")
    frame = pd.DataFrame(list(rows))
    for col in frame.columns:
        if frame[col].dtype == object:
            frame[col] = frame[col].fillna("").astype(str)
    ds = frame.rename_axis("run").to_xarray()
    units = {
        "H_re": "N m-1",
        "H_im": "N m-1",
        "H_stderr": "N m-1",
        "G_re": "N m-1",
        "G_im": "N m-1",
        "G_stderr": "N m-1",
        "chi_stderr": "1",
        "chi_phase": "rad",
        "chi_phase_stderr": "rad",
        "mean_lift": "N",
        "mean_lift_stderr": "N",
        "wavenumber": "m-1",
        "H_stderr_dof": "1",
        "G_stderr_dof": "1",
        "chi_stderr_dof": "1",
    }
    for name in ds.data_vars:
        unit = units.get(name) or (SYMBOLS[name].unit if name in SYMBOLS else None)
        if unit:
            ds[name].attrs["units"] = unit
    return ds
