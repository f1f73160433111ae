"""The profiles report: ``report.html`` and ``report.pdf`` from a ``washfit profiles`` folder.

Built like the campaign report and with its machinery (:mod:`washfit.report`): the tables are
:class:`washfit.report.tables.Table` / ``Section`` objects rendered by the shared Jinja2 macros
(``templates/_macros.html.j2``, ``_style.html.j2``) and by the PDF's page layout
(:mod:`washfit.report.pdf`); the figures are :mod:`washfit.report.profile_figures`. Nothing is
recomputed: the report reads scans.csv, series.csv, profiles.json and profiles_spectra.json.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import washfit
from washfit.core.atomic import atomic_path, write_text
from washfit.core.docs import fill_doc
from washfit.profiles.outputs import SCANS_CSV, SERIES_CSV, SERIES_UNITS, SPECTRA_JSON, SUMMARY_JSON
from washfit.records.results import ProfileSpectra, ProfilesSummary, read_profile_table
from washfit.report.tables import Section, Table, _flags, _s

__all__ = ["ProfilesResults", "build_profiles_report", "load_profiles", "profiles_sections"]

TITLE = "washfit profiles report"


@dataclass
@fill_doc
class ProfilesResults:
    """A ``washfit profiles`` output folder, loaded.

    Attributes
    ----------
    folder : pathlib.Path
        The output folder. [-]
    %(profiles_outputs)s
    """

    folder: Path
    scans: object
    series: object
    summary: ProfilesSummary
    spectra: ProfileSpectra


def load_profiles(folder):
    """Read a ``washfit profiles`` output folder.

    Parameters
    ----------
    folder : path-like

    Returns
    -------
    ProfilesResults

    Raises
    ------
    washfit.report.ReportInputError
        When the folder lacks scans.csv or profiles.json.
    """
    import pandas as pd

    from washfit.report import ReportInputError

    folder = Path(folder)
    for name in (SCANS_CSV, SUMMARY_JSON):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: no {name} (not a washfit profiles output folder)")
    series = (
        read_profile_table(folder / SERIES_CSV)
        if (folder / SERIES_CSV).is_file()
        else pd.DataFrame()
    )
    spectra = folder / SPECTRA_JSON
    return ProfilesResults(
        folder,
        read_profile_table(folder / SCANS_CSV),
        series,
        ProfilesSummary.read(folder / SUMMARY_JSON),
        ProfileSpectra.read(spectra) if spectra.is_file() else ProfileSpectra(),
    )


def _pm(v, e, digits=3):
    if v is None or not math.isfinite(float(v)):
        return ""
    return (
        f"{float(v):.{digits}g} ± {float(e):.2g}"
        if e is not None and math.isfinite(float(e))
        else _s(v)
    )


def _series_table(res):
    rows, cls = [], []
    for _, r in res.series.iterrows():
        rows.append(
            [
                str(r["series"]),
                _s(r["velocity"]),
                _s(r["plow_mass"]),
                f"{r['first_lap']}–{r['last_lap']}",
                _s(r["n_scans"]),
                _pm(r["sigma_mode"], r["sigma_mode_stderr"]),
                _pm(r["sigma_band"], r["sigma_band_stderr"]),
                _pm(r["sigma_band_rms"], r["sigma_band_rms_stderr"]),
                _s(r["wavelength_first"]),
                _s(r["wavelength_last"]),
                _change(r),
                r["fixed_modes"].replace(";", ", "),
                _flags(r["flags"]),
            ]
        )
        cls.append("warn" if r["flags"] else "")
    u = SERIES_UNITS
    return Table(
        "Series (series.csv)",
        [
            "series",
            f"v [{u['velocity']}]",
            f"m [{u['plow_mass']}]",
            "laps",
            "scans",
            "σ mode / lap",
            "σ band, floor removed / lap",
            "σ band rms as in scans.csv / lap",
            "λ first [m]",
            "λ last [m]",
            "Δλ [m] (modes)",
            "fixed modes j",
            "flags",
        ],
        rows,
        row_class=cls,
        note="σ ± one standard error from the scans' noise floors; λ = L/j of the dominant mode; "
        "Δλ = λ last − λ first, in track modes j first − j last, starred where it exceeds one "
        "mode and both peaks stand above the noise (series.csv's wavelength_change_significant).",
    )


def _change(r):
    # Δλ [m] (Δj modes), starred when significant; empty for older series.csv files
    if "wavelength_change" not in r or not math.isfinite(float(r["wavelength_change"])):
        return ""
    star = " *" if str(r.get("wavelength_change_significant")) == "True" else ""
    return f"{float(r['wavelength_change']):+.3g} ({int(r['wavelength_change_modes']):+d}){star}"


def _scans_table(res):
    rows, cls = [], []
    for _, r in res.scans.iterrows():
        f, ser = str(r["file"]), str(r["series"])
        rows.append(
            [
                Path(f).name if Path(f).parent.name == ser else f,
                ser,
                _s(r["lap"]),
                str(r["status"]),
                _s(r["dominant_mode"]),
                _s(r["dominant_wavelength"]),
                _s(r["dominant_amplitude"] * 1e3),
                _s(r["band_rms"] * 1e3),
                _s(r["coverage"], 3),
                _flags(r["flags"]),
                r["reason"] if r["status"] == "failed" else "",
            ]
        )
        cls.append({"failed": "fail", "warn": "warn"}.get(str(r["status"]), ""))
    return Table(
        "Scans (scans.csv)",
        [
            "file (in its series' folder)",
            "series",
            "lap",
            "status",
            "j",
            "λ [m]",
            "|A_j| [mm]",
            "band rms [mm]",
            "coverage",
            "flags",
            "reason",
        ],
        rows,
        row_class=cls,
    )


def profiles_sections(res):
    """The report's sections: series and scans, files ignored, definitions, provenance.

    Parameters
    ----------
    res : ProfilesResults

    Returns
    -------
    dict of str to washfit.report.tables.Section

    Raises
    ------
    KeyError
        When series.csv or scans.csv lacks one of its columns.
    """
    s = res.summary
    c = s.counts
    main = Section(
        "scans",
        "Series and scans",
        lines=[
            (
                f"{sum(c.values())} scans: {c.get('ok', 0)} ok, {c.get('warn', 0)} with warnings, "
                f"{c.get('failed', 0)} failed; {len(res.series)} series with a growth rate."
            )
        ]
        + list(s.notes),
    )
    if len(res.series):
        main.tables.append(_series_table(res))
    if len(res.scans):
        main.tables.append(_scans_table(res))
    ign = s.ignored
    if ign:
        main.tables.append(
            Table("Files ignored", ["file", "why"], [[f["file"], f["reason"]] for f in ign])
        )
    defs = Section(
        "definitions",
        "Definitions and criteria",
        lines=[
            "Modes are the track's own, k_j = 2πj/L over one closed lap: no window, no detrend.",
        ],
    )
    defs.tables.append(
        Table("Criteria", ["what", "criterion"], [[k, v] for k, v in sorted(s.criteria.items())])
    )
    prov = Section(
        "provenance",
        "Provenance",
        lines=[
            (
                f"washfit {s.washfit_version or washfit.__version__}; inputs: "
                f"{', '.join(s.inputs)}; manifests: {', '.join(s.manifests) or 'none'}."
            ),
            "Settings: " + ", ".join(f"{k} = {v}" for k, v in sorted(s.settings.items())) + ".",
        ],
    )
    prov.tables.append(
        Table(
            "Input files",
            ["file", "status", "sha256"],
            [[f["file"], f["status"], f["sha256"] or ""] for f in s.files],
        )
    )
    return {"scans": main, "definitions": defs, "provenance": prov}


def _key_lines(res):
    ser = res.series
    if not len(ser):
        return ["No series has two usable scans: no growth rate."]
    out = []
    for _, r in ser.head(6).iterrows():
        out.append(
            f"{r['series']}: σ = {_pm(r['sigma_mode'], r['sigma_mode_stderr'])} per lap "
            f"(laps {r['first_lap']}–{r['last_lap']}), λ = {_s(r['wavelength_last'])} m"
            + (" — likely saturated: σ is a lower bound" if "saturated" in r["flags"] else "")
        )
    if len(ser) > 6:
        out.append(f"… and {len(ser) - 6} more series (table below).")
    return out


def render_profiles_html(res, figures):
    """The profiles report as one HTML string (the campaign report's style and macros).

    Parameters
    ----------
    res : ProfilesResults
    figures : list of FigureResult

    Returns
    -------
    str

    Raises
    ------
    jinja2.TemplateError
        When the template is broken (a packaging error, not a user error).
    """
    from washfit.report.html import _environment, figure_entries

    figs = figure_entries(figures)
    sections = profiles_sections(res)
    toc = [
        {"key": "scans", "title": sections["scans"].title, "children": []},
        {"key": "figures", "title": "Figures", "children": figs},
        {"key": "definitions", "title": sections["definitions"].title, "children": []},
        {"key": "provenance", "title": sections["provenance"].title, "children": []},
    ]
    c = res.summary.counts
    return (
        _environment()
        .get_template("profiles.html.j2")
        .render(
            title=TITLE,
            version=washfit.__version__,
            inputs=", ".join(res.summary.inputs),
            counts=c,
            key_lines=_key_lines(res),
            toc=toc,
            sections=sections,
            figures=figs,
        )
    )


def write_profiles_pdf(res, path, figures):
    """Write the PDF (directly: wrap in ``atomic_path``); the figures are re-laid onto A4.

    Parameters
    ----------
    res : ProfilesResults
    path : path-like
    figures : list of FigureResult

    Returns
    -------
    int
        Pages written. [1]

    Raises
    ------
    OSError
        When `path` cannot be written.
    """
    from washfit.report import pdf

    sections = profiles_sections(res)
    parts = [sections["scans"], *figures, sections["definitions"], sections["provenance"]]

    def title_lines(page_of):
        out = [(TITLE, "h1"), (f"Inputs: {', '.join(res.summary.inputs)}", "p")]
        out += [(x, "p") for line in _key_lines(res) for x in pdf._wrap(line, 100)]
        out += [("", ""), ("Contents", "h2")]
        out += [(f"{t[:90]:<92}{page_of[k]:>4}", "toc") for k, t in page_of["order"]]
        missing = [f for f in figures if not f.ok]
        if missing:
            out += [("", ""), ("Figures left out", "h3")] + [
                (f"- {f.title}: {f.reason}", "p") for f in missing
            ]
        return out

    return pdf.write_parts(path, parts, title_lines, title=TITLE, name="profiles report")


def build_profiles_report(folder, html_name="report.html", pdf_name="report.pdf", results=None):
    """Build report.html and report.pdf in a ``washfit profiles`` output folder, atomically.

    Parameters
    ----------
    folder : path-like
    html_name, pdf_name : str
    results : ProfilesResults, optional
        The results in memory (``washfit profiles`` passes its records); default: read from
        `folder` with :func:`load_profiles`.

    Returns
    -------
    pathlib.Path, pathlib.Path

    Raises
    ------
    washfit.report.ReportInputError
        When the folder is not a profiles output folder.
    OSError
        When a report cannot be written (the previous file is then intact).
    """
    from washfit.report.profile_figures import all_figures

    folder = Path(folder)
    res = results if results is not None else load_profiles(folder)
    figures = all_figures(res.series, res.spectra)
    html_path, pdf_path = folder / html_name, folder / pdf_name
    write_text(html_path, render_profiles_html(res, figures))
    with atomic_path(pdf_path) as tmp:
        write_profiles_pdf(res, tmp, figures)
    return html_path, pdf_path
