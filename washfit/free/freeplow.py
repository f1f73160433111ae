"""The free-plow scenes: ripple growth lap by lap (free_growth), emerging wavelength (free_flat).

A free plow run is many laps of the circular track, each plowing the bed the previous lap left.
On the canonical dataset (see :mod:`washfit.io`) the bed is seen in the plow tip's frame by the
front telemeter (``bed_ahead`` = h_{n-1} during lap n), the rear one (``bed_behind`` = h_n) and,
through the arm, the plow height (``plow_height`` = y_n, h_n = chi y_n).

Growth (both scenes, :mod:`washfit.free.growth`): each mode's complex amplitude is taken over every
pair of consecutive laps (a two-lap Hann window in the mode's own basis: the one-lap DFT leaked
the growing, drifting mode through the lap's seam, which biased sigma), the front
and rear telemeters combined (their difference on the beds both saw is the telemeter noise), and
the series fitted as a complex AR(1) process (least squares; the error from the fitted bed's force
noise and the telemeter noise, both carried through the overlapping windows) over its linear
window, found from the data by a test of slowing growth (recorded per run:
``growth_window_first``, ``growth_window_last``, ``growth_window_z``, ``growth_saturates``). The
verdict ``growth`` is "grew" / "decayed" / "undetermined" from sigma +- 2 stderr.

free_growth: sigma of the shaped mode. free_flat: every track mode of the band (the laws'
domain, 10-125 m-1) is fitted over the dominant mode's window and sigma is that of the fastest
one (:func:`washfit.free.growth.fastest_measured_mode`); a bed that relaxes up to the floor its
force noise sustains has |lambda| < 1 there. The dominant wavenumber is the peak of the periodogram
|A_j|^2 of the last beds over the modes of a wavenumber band (default the laws' domain, 10-125 m-1:
lap-periodic track unevenness and the model's long-wave branch lie below it), from lap profiles
(bins of track position, one DFT per lap); the pattern band's rms growth over the second half of the
laps is kept as ``sigma_rms`` and ``growth_rms``.

The previous estimator (one-lap DFT, slope of ln |A|, noise from the neighbouring modes, which
carry the ripple's own seam leakage) stays available as :func:`fit_growth`.

:func:`growth_table` and :func:`wavenumber_table` compare measured sigma with sigma_th(k) (the
paper's Fig. 8) and k_exp with k_th (Fig. 9).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.core.checks import finite_or_none, positive_float
from washfit.core.errors import WashfitError
from washfit.free import growth, saturation
from washfit.records import schema
from washfit.stats.pattern import PATTERN_BAND

__all__ = [
    "TRANSIENT_CRITERION",
    "FreePlowError",
    "analyze_free_run",
    "bed_series",
    "fit_growth",
    "growth_table",
    "lap_profiles",
    "mode_amplitudes",
    "wavenumber_table",
]

#: The transient criterion, in words (also in every result).
TRANSIENT_CRITERION = (
    "incomplete laps and the first {skip} bed(s) of the series (h_0, the shaped bed the plow was "
    "released on) are left out; then the earliest remaining bed is dropped while its ln amplitude "
    "lies more than {z:g} standard errors off the line fitted to the later ones, keeping at least "
    "{min_laps} beds"
)


#: free_flat: "grew" when the band's rms grows over the second half of the laps by more than this
#: many standard errors.
GREW_Z = 2.0


class FreePlowError(WashfitError, ValueError):
    """A free-plow run cannot be analysed (no bed signal, too few complete laps)."""


# --------------------------------------------------------------------------------------------
# per-lap profiles and mode amplitudes (pure numpy)


def lap_profiles(x, h, lap, track_length, n_bins=None, min_coverage=0.9):
    """Average a signal into bins of track position, one profile per lap.

    Parameters
    ----------
    x : array_like
        Track position of each sample, in [0, L). [m]
    h : array_like
        Signal (NaN = missing). [m]
    lap : array_like of int
        Lap number of each sample. [1]
    track_length : float
        Track length L. [m]
    n_bins : int, optional
        Bins per lap (default: a power of two with at least ~2 samples per bin, at most 4096). [1]
    min_coverage : float, optional
        Share of a lap's bins that must hold data for the lap to count as complete. [1]

    Returns
    -------
    laps : numpy.ndarray of int
        The complete laps. [1]
    profiles : numpy.ndarray, shape (n_laps, n_bins)
        Bin averages, empty bins filled by periodic linear interpolation. [m]
    coverage : numpy.ndarray
        Share of bins with data, per complete lap. [1]

    Raises
    ------
    FreePlowError
        When the inputs differ in length or the track length is not positive.
    """
    x = np.asarray(x, dtype=float).ravel()
    h = np.asarray(h, dtype=float).ravel()
    lap = np.asarray(lap).ravel().astype(np.int64)
    if not (x.size == h.size == lap.size):
        raise FreePlowError(f"x, signal and lap differ in length ({x.size}, {h.size}, {lap.size})")
    L = positive_float(track_length, "track_length", FreePlowError)
    ok = np.isfinite(h) & np.isfinite(x)
    if not ok.any():
        return np.zeros(0, int), np.zeros((0, n_bins or 1)), np.zeros(0)
    lap0 = lap.min()
    nl = int(lap.max() - lap0 + 1)
    if n_bins is None:
        per_lap = ok.sum() / max(len(np.unique(lap[ok])), 1)
        n_bins = int(min(4096, 2 ** max(4, math.floor(math.log2(max(per_lap / 2, 16))))))
    b = np.floor(np.mod(x[ok], L) / L * n_bins).astype(np.int64) % n_bins
    idx = (lap[ok] - lap0) * n_bins + b
    cnt = np.bincount(idx, minlength=nl * n_bins).reshape(nl, n_bins)
    tot = np.bincount(idx, weights=h[ok], minlength=nl * n_bins).reshape(nl, n_bins)
    cov = (cnt > 0).mean(axis=1)
    keep = cov >= min_coverage
    laps = np.arange(lap0, lap0 + nl)[keep]
    cnt, tot = cnt[keep], tot[keep]
    prof = np.empty(cnt.shape)
    centres = np.arange(n_bins) + 0.5
    for i in range(cnt.shape[0]):
        have = cnt[i] > 0
        p = np.zeros(n_bins)
        p[have] = tot[i, have] / cnt[i, have]
        if not have.all():
            xp = centres[have]
            p[~have] = np.interp(centres[~have], xp, p[have], period=n_bins)
        prof[i] = p
    return laps, prof, cov[keep]


def mode_amplitudes(profiles, track_length):
    """Complex amplitudes A_j of the track modes k_j = 2 pi j / L in binned lap profiles.

    With h(x) = Re(sum_j A_j e^{i k_j x}); the bin centres' offset and the bin average's
    attenuation sinc(k dx / 2) are taken out.

    Parameters
    ----------
    profiles : array_like, shape (n_laps, n_bins)
        Bin-averaged profiles from :func:`lap_profiles`. [m]
    track_length : float
        Track length L. [m]

    Returns
    -------
    k : numpy.ndarray
        Wavenumbers of the modes j = 0 .. n_bins/2. [m-1]
    A : numpy.ndarray of complex, shape (n_laps, n_modes)
        Amplitudes (A_0 is the mean, not doubled). [m]
    """
    P = np.asarray(profiles, dtype=float)
    n = P.shape[-1]
    F = np.fft.rfft(P, axis=-1) * (2.0 / n)
    F[..., 0] *= 0.5
    j = np.arange(F.shape[-1])
    k = 2 * np.pi * j / float(track_length)
    dx = float(track_length) / n
    # Bins are centred at (m + 1/2) dx and average over dx: undo both.
    F = F * np.exp(-0.5j * k * dx) / np.sinc(k * dx / (2 * np.pi))
    return k, F


# --------------------------------------------------------------------------------------------
# growth fit


def _wls(n, y, w):
    W = w.sum()
    nb = (w * n).sum() / W
    yb = (w * y).sum() / W
    Sxx = (w * (n - nb) ** 2).sum()
    slope = (w * (n - nb) * (y - yb)).sum() / Sxx
    icpt = yb - slope * nb
    r = y - icpt - slope * n
    dof = n.size - 2
    redchi = float((w * r * r).sum() / dof) if dof > 0 else float("nan")
    return slope, icpt, 1.0 / Sxx, 1.0 / W, nb, redchi


def fit_growth(index, amplitude, amplitude_stderr, skip=1, transient_z=3.0, min_laps=4, floor=True):
    """Growth rate per lap from amplitudes lap by lap, leaving out the release transient.

    Fit: ln |A_n| = a + sigma n, weights (|A_n| / s_n)^2 (s_n the per-component standard error:
    the error of ln |A| for a circular error). Standard errors from the weighted covariance, scaled
    by the reduced chi-square when it exceeds 1 (bed roughness evolves with the ripple, so lap
    amplitudes scatter more than the noise floor says).

    Transient criterion: the first `skip` points are left out; then the earliest remaining point
    is dropped while it lies more than `transient_z` standard errors (its own, scaled, and the
    line's prediction error combined) off the line fitted to the later points, keeping at least
    `min_laps` points.

    Parameters
    ----------
    index : array_like of int
        Lap (or bed) number of each amplitude, increasing. [1]
    amplitude : array_like
        |A_n|. [m]
    amplitude_stderr : array_like
        Per-component standard error of A_n. [m]
    skip : int, optional
        Points always left out at the start. [1]
    transient_z : float, optional
        Threshold of the transient test. [1]
    min_laps : int, optional
        Fewest points of the fit. [1]
    floor : bool, optional
        Never scale the errors below the given ones (default). False: the errors follow the
        residuals alone (for amplitudes whose given errors are only rough weights).

    Returns
    -------
    dict
        ``sigma`` [1], ``sigma_stderr`` [1], ``intercept`` [1], ``redchi`` [1], ``used`` (the
        indices fitted), ``transient`` (the indices left out at the start), ``criterion`` (str).

    Raises
    ------
    FreePlowError
        When fewer than `min_laps` usable points remain.
    """
    n = np.asarray(index, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    s = np.asarray(amplitude_stderr, dtype=float)
    good = np.isfinite(a) & (a > 0) & np.isfinite(s) & (s > 0)
    n, a, s = n[good], a[good], s[good]
    crit = TRANSIENT_CRITERION.format(skip=skip, z=transient_z, min_laps=min_laps)
    if n.size - skip < min_laps:
        raise FreePlowError(
            f"{n.size} usable laps; the growth fit needs {skip} + {min_laps} (criterion: {crit})"
        )
    y = np.log(a)
    w = (a / s) ** 2
    start = skip
    while n.size - start > min_laps:
        sl, ic, vs, vw, nb, rc = _wls(n[start + 1 :], y[start + 1 :], w[start + 1 :])
        scale = max(rc, 1.0) if math.isfinite(rc) else 1.0
        pred_var = (vw + vs * (n[start] - nb) ** 2) * scale
        z = (y[start] - ic - sl * n[start]) / math.sqrt(scale / w[start] + pred_var)
        if abs(z) <= transient_z:
            break
        start += 1
    sl, ic, vs, vw, nb, rc = _wls(n[start:], y[start:], w[start:])
    scale = (max(rc, 1.0) if floor else rc) if math.isfinite(rc) else 1.0
    return {
        "sigma": float(sl),
        "sigma_stderr": float(math.sqrt(vs * scale)),
        "intercept": float(ic),
        "redchi": rc,
        "used": n[start:].astype(int).tolist(),
        "transient": n[:start].astype(int).tolist(),
        "criterion": crit,
    }


# --------------------------------------------------------------------------------------------
# the dataset level


def _attr(ds, name, default=None):
    v = ds.attrs.get(name, default)
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


def _coord(ds, name):
    if name in ds.coords or name in ds.variables:
        return np.asarray(ds[name].values)
    raise FreePlowError(f"{_src(ds)}: the dataset has no '{name}' coordinate")


def _src(ds):
    return ds.attrs.get("source_file") or ds.attrs.get("run_id") or "dataset"


SOURCES = {
    # variable: offset of the bed index against the lap number (bed_ahead in lap n is h_{n-1})
    "bed_ahead": -1,
    "bed_behind": 0,
    "plow_height": 0,
}


def bed_series(ds, k_range=(10.0, 125.0), n_bins=None, min_coverage=0.9):
    """Mode amplitudes of every bed a free run saw, per signal.

    Parameters
    ----------
    ds : xarray.Dataset
        Canonical free run (coords ``x``, ``lap``; any of ``bed_ahead``, ``bed_behind``,
        ``plow_height``; attr ``track_length``).
    k_range : tuple of float, optional
        Band of the periodogram. [m-1]
    n_bins : int, optional
        Bins per lap. [1]
    min_coverage : float, optional
        Share of a lap's bins that must hold data. [1]

    Returns
    -------
    dict
        variable -> {"lap": laps, "bed": bed indices, "k": wavenumbers [m-1], "A": amplitudes
        (n_laps, n_modes) [m], "coverage"}.

    Raises
    ------
    FreePlowError
        When the dataset has no track length, coordinates or bed signal.
    """
    L = _attr(ds, "track_length")
    if not L or L <= 0:
        raise FreePlowError(f"{_src(ds)}: attribute 'track_length' missing or not positive")
    x = _coord(ds, "x")
    lap = _coord(ds, "lap")
    out = {}
    for var, off in SOURCES.items():
        if var not in ds.data_vars:
            continue
        laps, prof, cov = lap_profiles(
            x, ds[var].values, lap, L, n_bins=n_bins, min_coverage=min_coverage
        )
        if ds.attrs.get("reader") != "profile_scan":
            # Lap 0 of a record is the stretch before the first pulse: never a whole lap.
            laps, prof, cov = laps[laps >= 1], prof[laps >= 1], cov[laps >= 1]
        if laps.size == 0:
            continue
        k, A = mode_amplitudes(prof, L)
        out[var] = {"lap": laps, "bed": laps + off, "k": k, "A": A, "coverage": cov}
    if not out:
        raise FreePlowError(
            f"{_src(ds)}: no complete lap of bed_ahead, bed_behind or plow_height "
            f"(coverage >= {min_coverage:.0%} of the track)"
        )
    return out


def _band(k, k_range):
    lo, hi = k_range
    return np.flatnonzero((k >= lo * (1 - 1e-9)) & (k <= hi * (1 + 1e-9)) & (k > 0))


def analyze_free_run(
    ds,
    k_range=(10.0, 125.0),
    min_laps=4,
    n_last=1,
    n_bins=None,
    min_coverage=0.9,
    periodogram=False,
):
    """Growth rate and emerging wavenumber of a free-plow run (free_growth or free_flat).

    Parameters
    ----------
    ds : xarray.Dataset
        Canonical run dataset of a free scene (coords ``x``, ``lap``; ``bed_ahead``,
        ``bed_behind`` and/or ``plow_height``; attrs ``scene``, ``track_length``,
        ``excitation_wavenumber`` for free_growth). Lab profile scans read by
        :func:`washfit.profiles.read_profile_scans` are accepted too.
    k_range : tuple of float, optional
        Wavenumber band of the free_flat periodogram. [m-1]
    min_laps : int, optional
        Fewest laps of the pattern band's rms fit (free_flat). [1]
    n_last : int, optional
        free_flat: number of last beds whose periodograms are summed for k_dominant. [1]
    n_bins : int, optional
        Bins per lap of the profiles. [1]
    min_coverage : float, optional
        Share of a lap's bins that must hold data for it to count. [1]
    periodogram : bool, optional
        Add the last beds' periodogram (``periodogram_k`` [m-1], ``periodogram_power`` [m2]).

    Returns
    -------
    dict
        A runs.csv row's free-plow part: ``status`` ("ok", or "warn" with a ``reason``),
        ``sigma`` [1], ``sigma_stderr`` [1], ``k_dominant`` [m-1], ``growth`` ("grew" /
        "decayed" / "undetermined"), ``n_laps`` (complete laps), ``amplitude`` (|Z| per
        two-lap window, list, None where missing) [m], ``amplitude_bed`` (window centres, bed
        index + 1/2) [1], ``wavenumber`` (analysed mode) [m-1], ``growth_window_first``,
        ``growth_window_last`` (the linear window) [1], ``growth_window_z`` [1],
        ``growth_saturates``, ``growth_drift`` (phase advance per lap) [rad], ``drift_phase``
        (the same) and ``drift_phase_stderr`` [rad], ``drift`` (-drift_phase / k, the pattern's
        shift per lap along the plow's travel) and ``drift_stderr`` [m], ``amplitude_phase``
        (arg Z per window) [rad],
        ``growth_noise_share`` [1], ``sigma_angle``, ``sigma_angle_stderr`` (from the plow
        height), ``criterion``, ``source``, ``flags`` (";"-joined) and for free_flat
        ``k_fastest`` [m-1], ``sigma_rms``, ``sigma_rms_stderr``, ``growth_rms``, ``rms`` (per
        bed) [m], ``rms_bed`` (its bed indices) [1]. Lists are JSON-able (None for missing
        values); they are the growth Dataset's (:mod:`washfit.records.growth`), not runs.csv's.

    Raises
    ------
    FreePlowError
        When the run has no bed signal, no track length, too few laps, or a free_growth run has
        no shaped wavenumber.
    """
    scene = str(ds.attrs.get("scene", "free_growth"))
    series = bed_series(ds, k_range=k_range, n_bins=n_bins, min_coverage=min_coverage)
    L = _attr(ds, "track_length")
    any_s = next(iter(series.values()))
    k = any_s["k"]
    n_laps = int(max(len(s["lap"]) for s in series.values()))
    flags = []
    out = {
        "scene": scene,
        "n_laps": n_laps,
        "flags": flags,
        "sigma": float("nan"),
        "sigma_stderr": float("nan"),
        "k_dominant": float("nan"),
        "growth": "",
        "amplitude": [],
        "amplitude_bed": [],
        "amplitude_phase": [],
        "drift": float("nan"),
        "drift_stderr": float("nan"),
        "drift_phase": float("nan"),
        "drift_phase_stderr": float("nan"),
        "criterion": "",
        "sigma_angle": float("nan"),
        "sigma_angle_stderr": float("nan"),
        "wavenumber": float("nan"),
    }

    band = _band(k, k_range)
    if band.size == 0:
        raise FreePlowError(f"{_src(ds)}: no track mode in k = {k_range} m-1 at this resolution")
    # Periodogram of the latest beds: the one signal that saw them (rear, else front, else angle).
    pvar = next(v for v in ("bed_behind", "bed_ahead", "plow_height") if v in series)
    Ap = series[pvar]["A"]
    power = np.sum(np.abs(Ap[-n_last:, band]) ** 2, axis=0)
    jd = band[int(np.argmax(power))]
    out["k_dominant"] = float(k[jd])
    if periodogram:
        out["periodogram_k"], out["periodogram_power"] = k[band].tolist(), power.tolist()

    # a scene with an excitation (free_growth) grows from its shaped mode (scenes.json)
    shaped = scene in schema.scene_names() and schema.scene(scene).excited
    if shaped:
        j0 = _shaped_mode(ds, k, L, flags)
        _shaped_growth(ds, out, j0, L)
    else:
        _pattern_growth(out, series[pvar], k, band, jd, min_laps)
        _flat_growth(ds, out, band, jd, L)
    _angle_growth(ds, out, L)
    _beyond_linear(out, series, pvar, k, band)
    return _free_row(out)


def _beyond_linear(out, series, pvar, k, band):
    """Past the linear window: saturation of the analysed mode, coarsening of the pattern
    (:mod:`washfit.free.saturation`); `pvar` is the periodogram's signal in `series`."""
    first = out.get("growth_window_first", float("nan"))
    amp = np.array([np.nan if a is None else a for a in out["amplitude"]], dtype=float)
    bed = np.asarray(out["amplitude_bed"], dtype=float)
    keep = bed >= first if math.isfinite(first) else np.ones(bed.size, bool)
    sat = saturation.saturation_fit(bed[keep], amp[keep])
    sat["saturated"] = str(bool(sat["saturated"]))
    out.update(sat)
    # the telemeters' readings of each bed (both, when both read it); the angle only without them
    tele = [v for v in ("bed_behind", "bed_ahead") if v in series] or [pvar]
    reads = {v: saturation.wavelength_per_bed(k, series[v]["A"], band) for v in tele}
    beds, centroid, n_read, diff = saturation.combine_readings(
        [(series[v]["bed"], reads[v][1], series[v]["coverage"]) for v in tele]
    )
    s = series[pvar]
    mean = dict(zip(beds.tolist(), centroid.tolist(), strict=True))
    peak = reads[pvar][0]
    out["window_wavelength_bed"] = [float(b) for b in s["bed"]]
    out["window_wavelength"] = [finite_or_none(x) for x in peak]
    out["window_wavelength_centroid"] = [finite_or_none(mean.get(float(b))) for b in s["bed"]]
    # after the linear window; when too few beds follow it (a late or no window) after the
    # saturation lap, not from the first beds, read before a pattern formed
    after = out.get("growth_window_last", float("nan"))
    late = not (math.isfinite(after) and np.sum(beds > after) >= saturation.MIN_BEDS)
    lap = out.get("saturation_lap", float("nan"))
    if late and math.isfinite(lap) and np.sum(beds > lap) >= saturation.MIN_BEDS:
        after = lap
    out.update(
        saturation.coarsening(
            beds,
            centroid,
            after=after,
            n_read=n_read,
            difference=diff,
        )
    )
    if out["coarsening_jumps"]:
        out["flags"].append("pattern_jumps")


def _growth_signals(ds):
    """A free run's bed signals for :func:`washfit.free.growth.record_growth`, and their source."""
    sig = {
        v: (np.asarray(ds[v].values, float), SOURCES[v])
        for v in ("bed_ahead", "bed_behind")
        if v in ds.data_vars
    }
    if not sig and "plow_height" in ds.data_vars:
        sig = {"plow_height": (np.asarray(ds["plow_height"].values, float), 0)}
    return sig, "+".join(sig)


def _record(out, fit, res, i, k):
    """Copy one mode's growth fit (and its amplitude series) into the row; k its wavenumber."""
    out.update(_drift_fields(fit, k))
    out.update(
        sigma=fit["sigma"],
        sigma_stderr=fit["sigma_stderr"],
        growth=fit["growth"],
        growth_drift=fit["drift"],
        growth_noise_share=fit["noise_share"],
        growth_window_first=fit["window"][0] if fit["window"] else float("nan"),
        growth_window_last=fit["window"][1] if fit["window"] else float("nan"),
        growth_window_z=fit["window_z"],
        growth_saturates=bool(fit.get("saturates", False)),
        criterion=fit["criterion"],
    )
    out["amplitude_bed"] = [float(b) for b in res["bed"]]
    out["amplitude"] = [finite_or_none(a) for a in np.abs(res["Z"][:, i])]
    out["amplitude_phase"] = [finite_or_none(a) for a in np.angle(res["Z"][:, i])]
    if not fit["window_passed"] and fit["window"]:
        out["flags"].append("no_linear_growth_window")


def _drift_fields(fit, k):
    """The drift of the analysed mode from its AR(1) fit: phase advance per lap and distance.

    lambda = e^{sigma + i phi}: a ripple a cos(k x + theta) becomes a cos(k x + theta + phi), its
    crests moved by -phi / k, counted positive along the plow's travel (x increases with it). The
    amplitudes are taken in the plow tip's frame on the lap clock (bed index), so a static pattern
    has phi = 0 whatever the telemeters' distances.
    """
    phi, se = fit.get("drift", float("nan")), fit.get("drift_stderr", float("nan"))
    ok = k is not None and math.isfinite(k) and k > 0
    return {
        "drift_phase": phi,
        "drift_phase_stderr": se,
        "drift": -phi / k if ok else float("nan"),
        "drift_stderr": se / k if ok else float("nan"),
    }


def _shaped_growth(ds, out, j0, L):
    """free_growth: sigma of the shaped mode j0 over its linear window (washfit.free.growth)."""
    sig, out["source"] = _growth_signals(ds)
    out["wavenumber"] = float(2 * np.pi * j0 / L)
    res = growth.record_growth(
        _coord(ds, "x"),
        _coord(ds, "lap"),
        sig,
        L,
        [j0],
        min_bed=0 if ds.attrs.get("reader") == "profile_scan" else 1,
    )
    fit = res["fits"][0]
    if not math.isfinite(fit["sigma"]):
        out["flags"].append("too_few_laps")
        out["reason"] = (
            f"{_src(ds)}: {res['bed'].size} consecutive mode amplitudes; the growth fit "
            f"needs {growth.MIN_PAIRS + 1}"
        )
    _record(out, fit, res, 0, out["wavenumber"])


def _flat_growth(ds, out, band, jd, L):
    """free_flat: every band mode's sigma over the dominant mode's linear window; the fastest."""
    sig, out["source"] = _growth_signals(ds)
    # Every track mode of the band is searched. The dominant mode of the last bed is the largest
    # one, not necessarily the fastest (below v_c its level is the floor the force noise and
    # the initial roughness sustain, which depends on their spectra too), and a search cut at
    # k_dominant +- 35 % favoured the modes at its edges (their neighbour average is one-sided).
    # The windows' sums are taken by powers (growth._exp_sums), which keeps the whole band's
    # search affordable.
    modes = np.asarray(band)
    res = growth.record_growth(
        _coord(ds, "x"),
        _coord(ds, "lap"),
        sig,
        L,
        modes,
        extra_modes=0,
        shared_window=int(np.flatnonzero(modes == jd)[0]),
        min_bed=0 if ds.attrs.get("reader") == "profile_scan" else 1,
    )
    s = np.array([f["sigma"] for f in res["fits"]])
    e = np.array([f["sigma_stderr"] for f in res["fits"]])
    jf, _, _ = growth.fastest_measured_mode(modes, s, e)
    if jf < 0:
        out["flags"].append("too_few_laps")
        out["reason"] = f"{_src(ds)}: no mode's growth could be fitted"
        return
    i = int(np.flatnonzero(modes == jf)[0])
    growth.refine_mode(res, i)
    _record(out, res["fits"][i], res, i, 2 * np.pi * jf / L)
    out.update(wavenumber=float(2 * np.pi * jf / L), k_fastest=float(2 * np.pi * jf / L))


def _angle_growth(ds, out, L):
    """sigma of the analysed mode from the plow height alone (the arm's angle), when telemeters
    gave the row's sigma."""
    if "plow_height" not in ds.data_vars or out.get("source") == "plow_height":
        return
    k = out.get("wavenumber")
    if not k or not math.isfinite(k):
        return
    j = round(k * L / (2 * np.pi))
    res = growth.record_growth(
        _coord(ds, "x"),
        _coord(ds, "lap"),
        {"plow_height": (np.asarray(ds["plow_height"].values, float), 0)},
        L,
        [j],
    )
    f = res["fits"][0]
    out["sigma_angle"], out["sigma_angle_stderr"] = f["sigma"], f["sigma_stderr"]
    out["amplitude_angle"] = [finite_or_none(a) for a in np.abs(res["Z"][:, 0])]
    out["amplitude_angle_bed"] = [float(b) for b in res["bed"]]


def _shaped_mode(ds, k, L, flags):
    """The track mode j0 of a free_growth run's shaped ripple (k = 2 pi j0 / L)."""
    k0 = _attr(ds, "excitation_wavenumber")
    if not k0 or not math.isfinite(k0) or k0 <= 0:
        raise FreePlowError(f"{_src(ds)}: free_growth needs the property 'excitation_wavenumber'")
    j0 = round(k0 * L / (2 * np.pi))
    if abs(j0 * 2 * np.pi / L - k0) > 1e-6 * k0:
        flags.append("wavenumber_not_a_track_mode")
    if j0 >= k.size or j0 < 1:
        raise FreePlowError(f"{_src(ds)}: shaped mode k = {k0} m-1 beyond the profiles' resolution")
    return j0


def _pattern_growth(out, s, k, band, jd, min_laps):
    """free_flat: growth of the pattern band's rms height over the second half of the laps."""
    flags = out["flags"]
    # The pattern's own band (k_dominant +- 25 %): far modes that decay would mask its growth.
    edge = jd in (band[0], band[-1])
    band = band[np.abs(k[band] - k[jd]) <= PATTERN_BAND * k[jd]]
    rms = np.sqrt(np.sum(np.abs(s["A"][:, band]) ** 2, axis=1) / 2.0)
    out["rms_first"], out["rms_last"] = float(rms[0]), float(rms[-1])
    out["rms"] = [float(r) for r in rms]
    out["rms_bed"] = [float(b) for b in s["bed"]]
    # A forced but stable bed also roughens at first, then saturates: only growth that is
    # still exponential over the second half of the laps counts as "grew".
    bi = s["bed"]
    half = rms.size // 2
    # Lap rms values of one evolving bed are not independent draws: equal weights, and the
    # error from the residuals about the line.
    rel = np.full(rms.shape, 1.0 / math.sqrt(2 * band.size))
    try:
        fr = fit_growth(
            bi[half:],
            rms[half:],
            (rms * rel)[half:],
            skip=0,
            transient_z=np.inf,
            min_laps=min(min_laps, max(rms.size - half, 3)),
            floor=False,
        )
        out["sigma_rms"], out["sigma_rms_stderr"] = fr["sigma"], fr["sigma_stderr"]
        out["growth_rms"] = "grew" if fr["sigma"] > GREW_Z * fr["sigma_stderr"] else "decayed"
    except FreePlowError:
        out["sigma_rms"] = out["sigma_rms_stderr"] = float("nan")
        out["growth_rms"] = "grew" if rms[-1] > rms[0] else "decayed"
        flags.append("growth_from_first_and_last_lap_only")
    if edge:
        flags.append("k_dominant_at_band_edge")


def _free_row(out):
    """Status, reason and flags from the flags; non-finite list entries as None (JSON)."""
    flags = out["flags"]
    out["status"] = "warn" if flags else "ok"
    out.setdefault("reason", "; ".join(flags))
    out["flags"] = ";".join(flags)
    for key, val in list(out.items()):
        if isinstance(val, list):
            out[key] = [None if isinstance(e, float) and not math.isfinite(e) else e for e in val]
    return out


# --------------------------------------------------------------------------------------------
# comparison with the theory (Fig. 8, Fig. 9)


def _constant_values(constants):
    # Read through the one constants reader (plain numbers are values without error).
    from washfit.model.stability import parse_constants

    pc = parse_constants(constants)
    if pc["missing"]:
        raise FreePlowError(
            "constants: cannot compute sigma_th, missing " + ", ".join(pc["missing"])
        )
    return pc["values"]


def _scene_rows(runs, scenes, keep):
    # The runs.csv rows of `scenes` (names) that `keep` (a row mask) accepts; None when there
    # are none.
    if runs is None or len(runs) == 0 or "scene" not in runs:
        return None
    r = runs[runs["scene"].isin(scenes)].copy()
    r = r[keep(r)]
    return None if r.empty else r


#: The columns that name a run in the free-plow tables, first.
_RUN_KEYS = ["run_id", "velocity", "plow_mass"]


def _table_inputs(runs, constants, domain, quantity, keep):
    # A table's validity domain, the constants' values (FreePlowError when one is missing) and the
    # runs.csv rows of the scenes that yield `quantity` that `keep` accepts (None when none).
    from washfit.model.stability import Domain

    dom = Domain.from_any(domain)
    c = _constant_values(constants)
    return dom, c, _scene_rows(runs, schema.scenes_yielding(quantity), keep)


def growth_table(runs, constants, domain=None):
    """Measured growth rates against the theory sigma_th(k) (the paper's Fig. 8).

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv rows; free_growth rows (scene, run_id, velocity, plow_mass, wavenumber, sigma,
        sigma_stderr) are used.
    constants : dict
        constants.json content, or plain values {B0, C0, v0, chi, mu, rho}.
    domain : Domain or dict, optional
        Validity domain; rows outside it are flagged.

    Returns
    -------
    pandas.DataFrame
        run_id, velocity [m s-1], plow_mass [kg], wavenumber [m-1], wavelength [m], sigma,
        sigma_stderr, sigma_th [1], residual (sigma - sigma_th), z (residual / sigma_stderr),
        in_domain (bool).

    Raises
    ------
    FreePlowError
        When a constant that sigma_th needs is missing.
    """
    import pandas as pd

    from washfit.model.stability import growth_rate

    cols = [
        *_RUN_KEYS,
        "wavenumber",
        "wavelength",
        "sigma",
        "sigma_stderr",
        "sigma_th",
        "residual",
        "z",
        "in_domain",
    ]
    dom, c, r = _table_inputs(
        runs,
        constants,
        domain,
        "sigma",
        lambda r: np.isfinite(r["sigma"].astype(float)) & (r["wavenumber"].astype(float) > 0),
    )
    if r is None:
        return pd.DataFrame(columns=cols)
    k = r["wavenumber"].to_numpy(float)
    v = r["velocity"].to_numpy(float)
    m = r["plow_mass"].to_numpy(float)
    r["sigma_th"] = growth_rate(k, m, v, **c)
    r["wavelength"] = 2 * np.pi / k
    r["residual"] = r["sigma"].astype(float) - r["sigma_th"]
    se = r["sigma_stderr"].to_numpy(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r["z"] = np.where(se > 0, r["residual"] / np.where(se > 0, se, 1.0), np.nan)
    r["in_domain"] = (
        (v >= dom.velocity[0])
        & (v <= dom.velocity[1])
        & (k >= dom.wavenumber[0])
        & (k <= dom.wavenumber[1])
    )
    return r[cols].reset_index(drop=True)


def wavenumber_table(runs, constants, domain=None, track_length=5.0):
    """Emerging wavenumber k_exp against the fastest mode k_th (the paper's Fig. 9, bottom).

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv rows; free_flat rows (run_id, velocity, plow_mass, k_dominant, growth) are used.
    constants : dict
        constants.json content, or plain values.
    domain : Domain or dict, optional
        Validity domain: k_th is searched in its wavenumber range.
    track_length : float, optional
        Track length L for the track's best mode. [m]

    Returns
    -------
    pandas.DataFrame
        run_id, velocity [m s-1], plow_mass [kg], k_exp [m-1], k_th [m-1], k_th_track [m-1],
        sigma_th_star [1], unstable_th (sigma at k_th > 0), growth (measured), ratio (k_exp / k_th),
        k_th_on_edge.

    Raises
    ------
    FreePlowError
        When a constant that k_th needs is missing.
    """
    import pandas as pd

    from washfit.model.stability import fastest_mode

    cols = [
        *_RUN_KEYS,
        "k_exp",
        "k_th",
        "k_th_track",
        "sigma_th_star",
        "unstable_th",
        "growth",
        "ratio",
        "k_th_on_edge",
    ]
    dom, c, r = _table_inputs(
        runs, constants, domain, "k_dominant", lambda r: np.isfinite(r["k_dominant"].astype(float))
    )
    if r is None:
        return pd.DataFrame(columns=cols)
    fm = fastest_mode(
        r["plow_mass"].to_numpy(float),
        r["velocity"].to_numpy(float),
        **c,
        k_range=dom.wavenumber,
        track_length=track_length,
    )
    r["k_exp"] = r["k_dominant"].astype(float)
    r["k_th"] = fm["k_star"]
    r["k_th_track"] = fm["k_star_track"]
    r["sigma_th_star"] = fm["sigma_star"]
    r["unstable_th"] = fm["sigma_star"] > 0
    r["k_th_on_edge"] = fm["on_edge"]
    r["ratio"] = r["k_exp"] / r["k_th"]
    if "growth" not in r:
        r["growth"] = ""
    return r[cols].reset_index(drop=True)
