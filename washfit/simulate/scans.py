"""Synthetic lab profile scans with known wavelength and growth rate, in the labs' file layouts.

The bed after lap n of one series (one experiment) is, on a closed lap of length L sampled every
L/N::

    h_n(x) = Σ_fixed U_j cos(k_j x + φ_j)            track unevenness: the same in every scan
           + a_0 e^{σ n} cos(k_{j0} x + φ_0)          the ripple: wavelength L/j0, growth σ per lap
           + r_n(x)                                    bed roughness: new in every scan (modes up
                                                       to k = ROUGHNESS_KMAX), rms `roughness`
           + e_n(x)                                    sensor noise: white, rms `noise`

with k_j = 2πj/L. :func:`write_scan_series` writes one file per lap in one of :data:`LAYOUTS`
(delimiter, decimal mark, header, units as real scanners export them) and returns the truth.
Deterministic for a given seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from washfit.core.atomic import write_json, write_text
from washfit.core.errors import ConfigError

__all__ = [
    "LAYOUTS",
    "ROUGHNESS_KMAX",
    "ScanSeriesSpec",
    "format_scan",
    "scan_heights",
    "scan_specs",
    "write_scan_campaign",
    "write_scan_series",
]

#: Highest wavenumber of the simulated bed roughness. [m-1]
ROUGHNESS_KMAX = 400.0

#: File layouts: delimiter, decimal mark, header (None: none), position and height units.
LAYOUTS = {
    "tab_m_mm": dict(sep="\t", dec=".", header="position [m]\theight [mm]", pu=1.0, hu=1e-3),
    "semicolon_comma_mm_um": dict(sep=";", dec=",", header="X(mm);Z(µm)", pu=1e-3, hu=1e-6),
    "comma_mm_mm": dict(sep=",", dec=".", header="x [mm],height (mm)", pu=1e-3, hu=1e-3),
    "whitespace_noheader_mm_um": dict(sep=" ", dec=".", header=None, pu=1e-3, hu=1e-6),
    "tab_nounits_m_mm": dict(sep="\t", dec=".", header="x\tz centred", pu=1.0, hu=1e-3),
    "whitespace_comma_m_mm": dict(
        sep="   ", dec=",", header="position [m]   height [mm]", pu=1.0, hu=1e-3
    ),
}


@dataclass
class ScanSeriesSpec:
    """One simulated experiment's scans.

    Attributes
    ----------
    series : str
        Its name (the folder the scans go in).
    laps : tuple of int
        Laps after which the bed is scanned. [1]
    mode : int
        Ripple mode j0 (wavelength L / j0). [1]
    sigma : float
        Growth rate per lap. [1]
    amplitude0 : float
        Ripple amplitude extrapolated to lap 0. [m]
    track_length : float
        L. [m]
    n_points : int
        Samples per lap. [1]
    roughness, noise : float
        rms of the bed roughness and of the sensor noise. [m]
    unevenness : tuple of (int, float, float)
        Fixed modes (j, amplitude [m], phase [rad]).
    velocity, plow_mass : float
        Written to the manifest. [m s-1], [kg]
    layout : str
        One of :data:`LAYOUTS`.
    name : str
        File name pattern with ``{lap}``.
    dropout : float
        Share of samples written as NaN (in runs of 50). [1]
    """

    series: str = "v1.00_m0.25"
    laps: tuple = (5, 80)
    mode: int = 11
    sigma: float = 0.04
    amplitude0: float = 2e-4
    track_length: float = 4.46
    n_points: int = 17000
    roughness: float = 5e-5
    noise: float = 5e-6
    unevenness: tuple = ((1, 1.5e-3, 0.3), (3, 6e-4, 1.1))
    velocity: float = 1.0
    plow_mass: float = 0.25
    layout: str = "tab_m_mm"
    name: str = "Vuelta{lap}.txt"
    dropout: float = 0.0
    phase: float = 0.7
    extra: dict = field(default_factory=dict)


def _modes_to_grid(n, coeffs):
    # coeffs[j] complex amplitude A_j (h = Re Σ A_j e^{ikx}) on the grid x_i = i L / n.
    return np.fft.irfft(coeffs * (n / 2.0), n=n)


def scan_heights(spec, lap, rng):
    """Heights of the bed after `lap` on the scan grid.

    Parameters
    ----------
    spec : ScanSeriesSpec
    lap : int
        The lap. [1]
    rng : numpy.random.Generator

    Returns
    -------
    x : numpy.ndarray
        Positions i L / N. [m]
    h : numpy.ndarray
        Heights. [m]

    Raises
    ------
    IndexError
        When `spec.mode` or an unevenness mode exceeds n_points / 2.
    """
    n, L = spec.n_points, spec.track_length
    nm = n // 2 + 1
    c = np.zeros(nm, complex)
    for j, a, ph in spec.unevenness:
        c[j] += a * np.exp(1j * ph)
    c[spec.mode] += spec.amplitude0 * math.exp(spec.sigma * lap) * np.exp(1j * spec.phase)
    jr = np.arange(1, min(nm, int(ROUGHNESS_KMAX * L / (2 * math.pi)) + 1))
    s = spec.roughness / math.sqrt(jr.size)  # per component: rms² = Σ 2s²/2
    c[jr] += s * (rng.standard_normal(jr.size) + 1j * rng.standard_normal(jr.size))
    h = _modes_to_grid(n, c) + spec.noise * rng.standard_normal(n)
    if spec.dropout > 0:
        starts = rng.choice(n, size=max(1, int(spec.dropout * n / 50)), replace=False)
        for s0 in starts:
            h[s0 : s0 + 50] = np.nan
    return np.arange(n) * (L / n), h


def format_scan(x, h, layout):
    """The text of a scan file in `layout`.

    Parameters
    ----------
    x, h : numpy.ndarray
        Positions and heights. [m]
    layout : str or dict
        A key of :data:`LAYOUTS`, or such a dict.

    Returns
    -------
    str
        The file's text: the layout's header (if any), then one line per point.

    Raises
    ------
    KeyError
        When `layout` is not one of LAYOUTS.
    """
    lay = LAYOUTS[layout] if isinstance(layout, str) else layout
    xs = x / lay["pu"]
    hs = h / lay["hu"]
    pd_ = max(0, round(math.log10(lay["pu"] / 1e-6)))  # micrometre resolution
    hd_ = max(0, round(math.log10(lay["hu"] / 1e-8)))  # 10 nm resolution
    rows = [
        f"{a:.{pd_}f}{lay['sep']}{'nan' if not math.isfinite(b) else f'{b:.{hd_}f}'}"
        for a, b in zip(xs.tolist(), hs.tolist())
    ]
    if lay["dec"] == ",":
        rows = [r.replace(".", ",") for r in rows]
    head = [lay["header"]] if lay["header"] else []
    return "\n".join(head + rows) + "\n"


def _scan_spec(table, i, track_length, src):
    where = f"{src}: [[scans]] #{i + 1}"
    known = {f.name for f in fields(ScanSeriesSpec)} - {"extra"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; known: {sorted(known)}")
    kw = {"track_length": track_length, **table}
    if "series" not in kw:
        raise ConfigError(f"{where}: 'series' (the experiment's name and folder) is required")
    if kw.get("layout", "tab_m_mm") not in LAYOUTS:
        raise ConfigError(f"{where}: layout {kw['layout']!r} is not one of {sorted(LAYOUTS)}")
    laps = kw.get("laps", ScanSeriesSpec.laps)
    if (
        not isinstance(laps, (list, tuple))
        or not laps
        or any(not isinstance(n, int) or n < 0 for n in laps)
        or list(laps) != sorted(set(laps))
    ):
        raise ConfigError(f"{where}: laps must be increasing whole numbers >= 0, got {laps!r}")
    kw["laps"] = tuple(laps)
    kw["unevenness"] = tuple(tuple(u) for u in kw.get("unevenness", ScanSeriesSpec.unevenness))
    n = kw.get("n_points", ScanSeriesSpec.n_points)
    mode = kw.get("mode", ScanSeriesSpec.mode)
    if not (isinstance(n, int) and n >= 64 and isinstance(mode, int) and 1 <= mode < n // 2):
        raise ConfigError(f"{where}: n_points must be an integer >= 64 and mode in 1 .. n_points/2")
    return ScanSeriesSpec(**kw)


def scan_specs(tables, track_length, src="<dict>"):
    """The ``[[scans]]`` tables of a simulator campaign config, validated.

    Parameters
    ----------
    tables : list of dict
        One table per series: the fields of :class:`ScanSeriesSpec` (``series`` required;
        ``unevenness`` as a list of [j, amplitude, phase]).
    track_length : float
        Default L (the rig's). [m]
    src : str
        The config's name, for messages.

    Returns
    -------
    tuple of ScanSeriesSpec

    Raises
    ------
    ConfigError
        When a field is unknown or out of range, or two series share a name.
    """
    specs = tuple(_scan_spec(dict(t), i, track_length, src) for i, t in enumerate(tables))
    names = [s.series for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{src}: [[scans]] series named twice: {dup}")
    return specs


def write_scan_series(folder, spec, seed=0, manifest_rows=None):
    """Write one series' scans into `folder`/`spec.series` and return its truth.

    Parameters
    ----------
    folder : path-like
        Where the series' folder goes.
    spec : ScanSeriesSpec
    seed : int, optional
    manifest_rows : list, optional
        Appended with one manifest row (dict) per scan.

    Returns
    -------
    dict
        series, sigma [1], mode, wavelength [m], wavenumber [m-1], laps, files, layout,
        velocity [m s-1], plow_mass [kg], fixed_modes (j of the unevenness).

    Raises
    ------
    OSError
        When the folder cannot be written.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(13, spec.mode)))
    out = Path(folder) / spec.series
    files = []
    for lap in spec.laps:
        x, h = scan_heights(spec, lap, rng)
        f = out / spec.name.format(lap=lap)
        write_text(f, format_scan(x, h, spec.layout))
        files.append(f.relative_to(folder).as_posix())
        if manifest_rows is not None:
            lay = LAYOUTS[spec.layout]
            row = {
                "file": files[-1],
                "lap": lap,
                "series": spec.series,
                "velocity [m s-1]": spec.velocity,
                "plow_mass [kg]": spec.plow_mass,
            }
            if lay["header"] is None or "centred" in (lay["header"] or ""):
                row.update(position_unit=_name(lay["pu"]), height_unit=_name(lay["hu"]))
            row.update(spec.extra)
            manifest_rows.append(row)
    L = spec.track_length
    return {
        "series": spec.series,
        "sigma": spec.sigma,
        "mode": spec.mode,
        "wavelength": L / spec.mode,
        "wavenumber": 2 * math.pi * spec.mode / L,
        "laps": list(spec.laps),
        "files": files,
        "layout": spec.layout,
        "velocity": spec.velocity,
        "plow_mass": spec.plow_mass,
        "fixed_modes": [int(j) for j, _, _ in spec.unevenness],
        "track_length": L,
    }


def _name(f):
    return {1.0: "m", 1e-3: "mm", 1e-6: "um"}[f]


def write_scan_campaign(
    folder, specs, seed=0, manifest="scans_manifest.csv", subfolder=None, truth="scans_truth.json"
):
    """Write several series, a manifest (``manifest``, None for none) and their truth.

    Parameters
    ----------
    folder : path-like
    specs : sequence of ScanSeriesSpec
    seed : int, optional
    manifest : str or None, optional
        File name of the manifest written in `folder`.
    subfolder : str, optional
        Folder below `folder` that holds the series' folders (the manifest names it).
    truth : str or None, optional
        File name of the truth written in `folder` (None: not written).

    Returns
    -------
    list of dict
        The truth of each series (see :func:`write_scan_series`).

    Raises
    ------
    OSError
        When the folder cannot be written.
    """
    import pandas as pd

    folder = Path(folder)
    rows, out = [], []
    for i, spec in enumerate(specs):
        res = write_scan_series(folder / (subfolder or ""), spec, seed=seed + i, manifest_rows=rows)
        if subfolder:
            res["files"] = [f"{subfolder}/{f}" for f in res["files"]]
        out.append(res)
    if subfolder:
        for r in rows:
            r["file"] = f"{subfolder}/{r['file']}"
    if manifest:
        write_text(folder / manifest, pd.DataFrame(rows).to_csv(index=False))
    if truth:
        write_json(folder / truth, {"series": out, "seed": seed})
    return out
