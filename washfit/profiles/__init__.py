"""Lab profile scans: laser scans of the bed after chosen laps, to ripple wavelength and growth.

``washfit profiles INPUT... --out OUT`` (:func:`washfit.campaign.profiles.run_profiles`) reads
a manifest, a folder or files of scans, one closed lap per file, and writes ``scans.csv`` (one
row per scan: dominant mode, band rms, ...), ``series.csv`` (one row per experiment with two
scans or more: growth rates per lap with errors, wavelengths, fixed modes), ``profiles.json``
and a report (drawn by :mod:`washfit.report.profiles`; the command's stages are
:mod:`washfit.campaign.profiles`).

Modules, one job each::

    units       length units in headers and flags
    reader      one text table as written (delimiter, decimal mark, header, units named)
    geometry    the table in metres: units resolved, track length, plausibility
    naming      which files are scans, of which series and lap (manifest or file names)
    spectrum    the track's own modes of one scan and the per-scan figures (pure numpy)
    analysis    one scan from file to scans.csv row
    series      growth rates, wavelengths and fixed modes of one series
    outputs     scans.csv, series.csv, profiles.json, profiles_spectra.json
    dataset     scans as a free-run dataset for washfit.free.freeplow (the Python path)
"""

from washfit.profiles.dataset import read_profile, read_profile_scans
from washfit.profiles.units import LENGTH_UNITS, header_unit

__all__ = ["LENGTH_UNITS", "header_unit", "read_profile", "read_profile_scans"]
