"""``washfit profiles``: from a lab's scan files to scans.csv, series.csv and a report.

Stages: :func:`washfit.profiles.naming.discover` (which files, series, laps), one
:func:`washfit.profiles.analysis.analyze_scan` per file (one bad file never stops the others),
one :func:`washfit.profiles.series.analyze_series` per series with two usable scans or more,
then the outputs and the report.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import washfit
from washfit.profiles import analysis, naming, outputs, series, spectrum
from washfit.profiles.geometry import TRACK_RANGE, TRACK_TOLERANCE
from washfit.records.results import ProfileSpectra, ProfilesSummary

__all__ = ["ProfilesRun", "analyze_scans", "run_profiles"]

log = logging.getLogger(__name__)


@dataclass
class ProfilesRun:
    """What a ``washfit profiles`` run produced.

    Attributes
    ----------
    scans, series : pandas.DataFrame
        scans.csv and series.csv.
    summary : washfit.records.results.ProfilesSummary
        profiles.json.
    spectra : washfit.records.results.ProfileSpectra
        profiles_spectra.json (the report's profiles and spectra).
    results : list of ScanResult
    """

    scans: object
    series: object
    summary: ProfilesSummary
    spectra: ProfileSpectra
    results: list

    @property
    def n_failed(self):
        return int((self.scans["status"] == "failed").sum()) if len(self.scans) else 0


def _criteria(settings):
    return {
        "band": (
            f"modes with {settings.band[0]:g} <= k_j <= {settings.band[1]:g} m-1, k_j = 2 pi j / L"
        ),
        "near_tie": (
            f"second-strongest band mode with at least {spectrum.NEAR_TIE:.0%} of the peak's power"
        ),
        "coverage": (
            f"a scan fails when less than {settings.min_coverage:.0%} of the track holds heights"
        ),
        "track_length": (
            f"inferred (span + one spacing) or given; {TRACK_RANGE[0]:g}-{TRACK_RANGE[1]:g} m; "
            f"a scan may span the given length by {TRACK_TOLERANCE:.1%} more"
        ),
        "heights": (
            f"a scan fails when its band rms exceeds {analysis.MAX_RMS_OVER_WAVELENGTH:.0%} of the "
            "dominant wavelength (heights in the wrong unit)"
        ),
        "seam_jump": (
            f"flagged above {spectrum.SEAM_Z:g} standard errors and "
            f"{spectrum.SEAM_BAND_SHARE:.0%} of the band rms"
        ),
        "fixed_modes": (
            f"amplitude >= {series.FIXED_MIN_SNR:g} noise floors in every scan and complex "
            f"amplitude changing by <= {series.FIXED_TOLERANCE:.0%} between scans"
        ),
        "saturation": series.SERIES_FLAGS["growth_likely_saturated"],
        "lap_names": f"default pattern {naming.DEFAULT_LAP_PATTERN} on the name without extension",
    }


def analyze_scans(disc, settings):
    """Analyse every discovered scan and every series.

    Parameters
    ----------
    disc : washfit.profiles.naming.Discovery
    settings : washfit.profiles.analysis.Settings

    Returns
    -------
    results : list of ScanResult
    series_rows : list of dict
    notes : list of str
        Series without a growth rate, and why.

    Raises
    ------
    OSError
        When a scan file exists but cannot be opened (a bad file only fails its scan).
    """
    results = [analysis.analyze_scan(e, settings) for e in disc.entries]
    groups = {}
    for r in results:
        groups.setdefault(r.row["series"], []).append(r)
    rows, notes = [], []
    for name, group in groups.items():
        usable = [r for r in group if r.usable]
        if len(usable) < 2:
            notes.append(
                f"series {name!r}: {len(usable)} usable scan(s) of {len(group)}: no growth rate"
            )
            continue
        rows.append(
            series.analyze_series(name, usable, settings.band, n_failed=len(group) - len(usable))
        )
    return results, rows, notes


def _summary(disc, results, notes, settings, inputs, lap_pattern):
    from washfit.io import sha256

    counts = {s: sum(r.row["status"] == s for r in results) for s in ("ok", "warn", "failed")}
    files = []
    for e, r in zip(disc.entries, results):
        sha = sha256(e.path) if e.path.is_file() else None
        files.append(
            {
                "file": r.row["file"],
                "series": r.row["series"],
                "lap": r.row["lap"],
                "status": r.row["status"],
                "reason": r.row["reason"],
                "sha256": sha,
            }
        )
    st = asdict(settings)
    st["band"] = [float(b) for b in settings.band]
    st["lap_pattern"] = lap_pattern
    return ProfilesSummary(
        washfit_version=washfit.__version__,
        inputs=[str(p) for p in inputs],
        manifests=disc.manifests,
        counts=counts,
        files=files,
        ignored=[{"file": f, "reason": why} for f, why in disc.ignored],
        notes=notes,
        settings=st,
        criteria=_criteria(settings),
        units={"scans.csv": outputs.SCAN_UNITS, "series.csv": outputs.SERIES_UNITS},
    )


def run_profiles(
    inputs, out_dir, settings=None, lap_pattern=None, report=True, dry_check=False, named=None
):
    """Analyse lab profile scans into `out_dir` (scans.csv, series.csv, profiles.json, report).

    Parameters
    ----------
    inputs : sequence of path-like
        Manifest CSVs, folders, scan files.
    out_dir : path-like
        Output folder (created).
    settings : washfit.profiles.analysis.Settings, optional
    lap_pattern : str, optional
        Regular expression for the lap in file names (see :mod:`washfit.profiles.naming`).
    report : bool, optional
        Also write report.html and report.pdf.
    dry_check : bool, optional
        Refuse (RunFormatError) when the inputs hold no scan at all, before writing anything.
    named : path-like, optional
        The output folder profiles.json names, when `out_dir` is where a generation of it is
        built (``washfit analyze``'s staging folder); default `out_dir`.

    Returns
    -------
    ProfilesRun

    Raises
    ------
    washfit.core.errors.RunFormatError
        When an input does not exist, a manifest is unreadable or the pattern invalid.
    OSError
        When the outputs cannot be written.
    """
    settings = settings or analysis.Settings()
    out_dir = Path(out_dir)
    disc = naming.discover(inputs, lap_pattern)
    if dry_check and not disc.entries:
        ignored = "".join(f"\n  ignored: {f}: {why}" for f, why in disc.ignored[:20])
        raise naming.RunFormatError(", ".join(str(p) for p in inputs), "no scan found" + ignored)
    results, rows, notes = analyze_scans(disc, settings)
    scans = outputs.scans_frame(results)
    ser = outputs.series_frame(rows, results)
    summary = _summary(disc, results, notes, settings, inputs, lap_pattern)
    summary.out_dir = str(named if named is not None else out_dir)
    spectra = outputs.spectra_record(rows, results, settings.band)
    outputs.write_outputs(
        out_dir, scans, ser, summary, spectra, spectra_ds=outputs.spectra_dataset(results)
    )
    run = ProfilesRun(scans, ser, summary, spectra, results)
    if report:
        from washfit.report.profiles import build_profiles_report

        # From the files just written (small): the same bytes as `washfit profiles` rebuilding it
        # later, which in-memory tables (not rounded to the CSV's 8 digits) would not give.
        build_profiles_report(out_dir)
    return run
