"""The results layer: typed records of the files the stages hand each other.

One record per file ``washfit analyze`` writes about a campaign, each the only writer and the only
reader of its file:

============================  ==================  =====================================
record                        file                schema
============================  ==================  =====================================
:class:`RunRow`               ``runs.csv`` (row)  columns: :data:`RUNS_COLUMNS` first
:class:`Constants`            ``constants.json``  ``data_schema/constants.schema.json``
:class:`StabilityReport`      ``stability.json``  ``data_schema/stability.schema.json``
:class:`Summary`              ``summary.json``    ``data_schema/summary.schema.json``
============================  ==================  =====================================

and of the lab profile scans (``washfit profiles``, and ``washfit analyze`` for a campaign folder
holding a scan manifest): ``scans.csv`` and ``series.csv`` (:func:`scans_table`,
:func:`series_table`; columns :data:`SCAN_COLUMNS`, :data:`SERIES_COLUMNS` first, units in
:data:`SCAN_UNITS`, :data:`SERIES_UNITS`), ``profiles.json`` (:class:`ProfilesSummary`,
``data_schema/profiles.schema.json``) and ``profiles_spectra.json`` (:class:`ProfileSpectra`,
``data_schema/profiles_spectra.schema.json``).

Every record has ``to_json()`` (the plain dict written, keys as in the file) and
``from_json(data, source=...)`` (raises :class:`ResultsError` naming the file and the field when a
required key is missing or has the wrong type), plus ``read(path)`` / ``write(path)`` (atomic).
Keys a record does not model are kept in ``extra`` and written back, so a file read and written
again is byte-identical. Run rows convert to and from the runs table with :func:`runs_frame` and
:func:`rows_from_frame`; :func:`read_runs` reads runs.csv.

This module is pure data: it imports no analysis module, so every stage (laws, stability,
freeplow, the report, the benches) can read through it.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import ClassVar

import numpy as np
import pandas as pd

from washfit.core.atomic import jsonable, write_json, write_text
from washfit.core.docs import fill_doc
from washfit.core.errors import WashfitError
from washfit.records.display import html_table, text_table, value_pm
from washfit.records.growth import list_fields

__all__ = [
    "CONSTANT_NAMES",
    "GROUP_COLUMNS",
    "LIBRARIES",
    "RUNS_COLUMNS",
    "SCAN_COLUMNS",
    "SCAN_UNITS",
    "SERIES_COLUMNS",
    "SERIES_UNITS",
    "Constants",
    "Correlation",
    "Estimate",
    "ProfileSpectra",
    "ProfilesSummary",
    "ResultsError",
    "RunRow",
    "Spread",
    "StabilityReport",
    "Summary",
    "library_versions",
    "read_profile_table",
    "read_runs",
    "rows_from_frame",
    "runs_frame",
    "scans_table",
    "schema_path",
    "series_table",
    "write_profile_table",
]

#: The constants of constants.json, in order.
CONSTANT_NAMES = ("B0", "C0", "v0", "chi", "mu", "rho", "P")

#: The columns every runs.csv starts with, in this order (issue 7).
RUNS_COLUMNS = [
    "run_id",
    "scene",
    "status",
    "velocity",
    "plowed_mass",
    "plow_mass",
    "wavenumber",
    "omega",
    "H_re",
    "H_im",
    "H_stderr",
    "G_re",
    "G_im",
    "G_stderr",
    "chi",
    "chi_stderr",
    "sigma",
    "sigma_stderr",
    "k_dominant",
]
# Then the rest of the contract's per-run keys, then extras alphabetically, then the file.
_CONTRACT_COLUMNS = [
    "reason",
    "flags",
    "notes",
    "n_periods",
    "chi_phase",
    "chi_phase_stderr",
    "mean_lift",
    "mu",
    "snr",
    "growth",
]
_LAST = ["file"]
#: runs.csv columns that are text (empty string when missing), whatever they hold.
TEXT_COLUMNS = ("run_id", "scene", "status", "reason", "flags", "notes", "growth", "file")

#: The columns of groups.csv (one row per (<M>, v) group's fit of H), in this order.
GROUP_COLUMNS = (
    "plowed_mass",
    "velocity",
    "n_runs",
    "b",
    "b_stderr",
    "c",
    "c_stderr",
    "P",
    "P_stderr",
    "omega_c",
    "omega_c_stderr",
    "omega_c_phase",
    "omega_c_phase_stderr",
    "redchi",
    "n_omega",
    "flags",
)

#: The libraries whose versions summary.json records, by distribution name.
LIBRARIES = (
    "numpy",
    "scipy",
    "pandas",
    "xarray",
    "lmfit",
    "netCDF4",
    "matplotlib",
    "npTDMS",
    "Jinja2",
    "dask",
    "distributed",
)


class ResultsError(WashfitError, ValueError):
    """A results file does not have the form its record defines (the file and field are named)."""


def library_versions():
    """The installed version of each of :data:`LIBRARIES`, read from distribution metadata.

    Returns
    -------
    dict
        Distribution name -> version string, None when it is not installed. [-]
    """
    # Metadata only: no library is imported (dask would be slow) just to read its version.
    from importlib import metadata

    out = {}
    for dist in LIBRARIES:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def schema_path(name):
    """Return the JSON Schema of a results file.

    Parameters
    ----------
    name : {"constants", "stability", "summary"}
        The file's stem. [-]

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileNotFoundError
        When the schema is not installed next to the package nor in the source tree.
    """
    from washfit.records._paths import schema_file

    return schema_file(f"{name}.schema.json")


# ------------------------------------------------------------------------------ shared helpers


def _finite(x):
    # A JSON number as float, None for null / NaN / anything that is not a number.
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _need(data, key, types, source):
    # The value of a required key, with its type checked; the error names file and field.
    if key not in data:
        raise ResultsError(f"{source}: missing field {key!r}")
    value = data[key]
    if types is not None and not isinstance(value, types):
        names = " or ".join(t.__name__ for t in (types if isinstance(types, tuple) else (types,)))
        raise ResultsError(f"{source}: field {key!r} must be {names}, got {type(value).__name__}")
    return value


def _object(data, source):
    if not isinstance(data, dict):
        raise ResultsError(f"{source}: expected a JSON object, got {type(data).__name__}")
    return data


def _read_json(path):
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: not valid JSON ({exc})") from None


class _Record:
    """to_json / from_json / read / write for a record whose fields are the file's keys."""

    #: Field name -> accepted JSON types (None: any) of the keys every file must hold.
    _REQUIRED: ClassVar[dict] = {}
    #: File name, for error messages.
    FILE: ClassVar[str] = ""

    def to_json(self):
        """Return the record as the plain JSON dict written to its file.

        Returns
        -------
        dict
        """
        out = {f.name: _dump(getattr(self, f.name)) for f in fields(self) if f.name != "extra"}
        return jsonable({**self.extra, **out})

    @classmethod
    @fill_doc
    def from_json(cls, data, source=None):
        """Build the record from the JSON dict of its file.

        Parameters
        ----------
        %(record_json)s

        Returns
        -------
        record

        Raises
        ------
        ResultsError
            When `data` is not an object, or a required field is missing or of the wrong type.
        """
        source = source or cls.FILE
        data = _object(data, source)
        known = {f.name for f in fields(cls)} - {"extra"}
        for key, types in cls._REQUIRED.items():
            _need(data, key, types, source)
        kwargs = {k: cls._load(k, v, source) for k, v in data.items() if k in known}
        return cls(**kwargs, extra={k: v for k, v in data.items() if k not in known})

    @classmethod
    def _load(cls, key, value, source):
        return value

    @classmethod
    def read(cls, path):
        """Read the record from its file.

        Parameters
        ----------
        path : str or path-like
            The file. [-]

        Returns
        -------
        record

        Raises
        ------
        OSError
            When the file cannot be read.
        ResultsError
            When it is not valid JSON or not of the record's form (the file and field named).
        """
        return cls.from_json(_read_json(path), source=str(path))

    def write(self, path):
        """Write the record to `path` atomically (indented, key-sorted JSON).

        Raises
        ------
        OSError
            When the file cannot be written; a previous file is then intact.
        """
        write_json(path, self.to_json())


def _dump(value):
    return value.to_json() if hasattr(value, "to_json") else value


# ------------------------------------------------------------------------------ constants.json


@dataclass
class Spread:
    """The sand's run-to-run standard deviation of a constant (an estimate's ``spread``).

    Not the error of the mean (the estimate's ``stderr``): what one run scatters by around the
    population value, as the paper's χ = 0.9 ± 0.05 (``washfit.laws.randeff``).

    Attributes
    ----------
    value : float
        Between-run standard deviation τ (>= 0). [unit of the constant]
    stderr : float or None
        Its standard error (None when τ = 0, a boundary estimate). [unit of the constant]
    unit : str
        The constant's unit. [-]
    note : str or None
        How it was estimated. [-]
    """

    value: float
    stderr: float | None
    unit: str = ""
    note: str | None = None

    def to_json(self):
        """Return ``{"value", "stderr", "unit"[, "note"]}``."""
        out = {"value": self.value, "stderr": self.stderr, "unit": self.unit}
        if self.note is not None:
            out["note"] = self.note
        return out

    @classmethod
    def from_json(cls, data, source="constants.json"):
        """Build from one ``spread`` object.

        Raises
        ------
        ResultsError
            When it is not an object, or its value is not a finite number >= 0.
        """
        data = _object(data, source)
        value = _finite(data.get("value"))
        if value is None or value < 0:
            raise ResultsError(f"{source}: field 'spread.value' must be a finite number >= 0")
        if data.get("stderr") is not None and _finite(data.get("stderr")) is None:
            raise ResultsError(f"{source}: field 'spread.stderr' must be a finite number or null")
        return cls(
            value=value,
            stderr=_finite(data.get("stderr")),
            unit=str(data.get("unit") or ""),
            note=data.get("note"),
        )


@dataclass
class Estimate:
    """One constant of constants.json.

    Attributes
    ----------
    value, stderr : float or None
        The estimate and its standard error (None when undetermined). [unit]
    unit : str
        Its unit, as the glossary writes it. [-]
    method : str or None
        How it was obtained (absent when undetermined). [-]
    reason : str or None
        Why it is undetermined. [-]
    note : str or None
        A remark on a determined value. [-]
    profile_interval : dict or None
        v0 only: the profile-likelihood interval. [m s⁻¹]
    spread : Spread or None
        The sand's run-to-run standard deviation (χ, μ, B0, C0, P with random-effects
        pooling). [unit]
    """

    value: float | None
    stderr: float | None
    unit: str = ""
    method: str | None = None
    reason: str | None = None
    note: str | None = None
    profile_interval: dict | None = None
    spread: Spread | None = None
    extra: dict = field(default_factory=dict)

    _OPTIONAL: ClassVar[tuple] = ("method", "reason", "note", "profile_interval", "spread")

    def to_json(self):
        """Return the entry as written (optional keys only when set).

        Returns
        -------
        dict
        """
        out = {**self.extra, "value": self.value, "stderr": self.stderr, "unit": self.unit}
        out.update(
            {k: _dump(getattr(self, k)) for k in self._OPTIONAL if getattr(self, k) is not None}
        )
        return out

    @classmethod
    def from_json(cls, data, source="constants.json"):
        """Build from one entry; a bare number is a value without error.

        Raises
        ------
        ResultsError
            When the entry is neither an object nor a number, or its value is not a number.
        """
        if data is None:  # a null entry: undetermined, no reason given
            return cls(value=None, stderr=None)
        if _finite(data) is not None:
            return cls(value=float(data), stderr=None)
        data = _object(data, source)
        for key in ("value", "stderr"):
            if data.get(key) is not None and _finite(data.get(key)) is None:
                raise ResultsError(f"{source}: field {key!r} must be a finite number or null")
        known = ("value", "stderr", "unit") + cls._OPTIONAL
        spread = data.get("spread")
        return cls(
            value=_finite(data.get("value")),
            stderr=_finite(data.get("stderr")),
            unit=str(data.get("unit") or ""),
            **{k: data.get(k) for k in cls._OPTIONAL if k != "spread"},
            spread=None if spread is None else Spread.from_json(spread, source),
            extra={k: v for k, v in data.items() if k not in known},
        )


@dataclass
class Correlation:
    """The correlation matrix of the globally fitted constants.

    Attributes
    ----------
    names : list of str
        The parameters, in matrix order. [-]
    matrix : list of list of float or None
        Symmetric, ones on the diagonal; null where the fit gave none. [1]
    """

    names: list
    matrix: list

    def to_json(self):
        """Return ``{"names", "matrix"}``."""
        return {"names": list(self.names), "matrix": [list(r) for r in self.matrix]}

    @classmethod
    def from_json(cls, data, source="constants.json"):
        """Build from ``{"names": [...], "matrix": [[...]]}``.

        Raises
        ------
        ResultsError
            When the matrix is not square with one row per name.
        """
        data = _object(data, source)
        names = _need(data, "names", list, source)
        matrix = _need(data, "matrix", list, source)
        if len(matrix) != len(names) or any(
            not isinstance(r, list) or len(r) != len(names) for r in matrix
        ):
            raise ResultsError(
                f"{source}: field 'matrix' must be {len(names)} x {len(names)} "
                f"(one row and column per name)"
            )
        return cls(names=[str(n) for n in names], matrix=matrix)

    def array(self):
        """The matrix as floats, null entries (a correlation the fit could not give) as 0.

        Returns
        -------
        numpy.ndarray
        """
        return np.array(
            [[0.0 if r is None else float(r) for r in row] for row in self.matrix], dtype=float
        ).reshape(len(self.names), len(self.names))

    def frame(self):
        """The matrix as a square DataFrame indexed by name (null entries NaN).

        Returns
        -------
        pandas.DataFrame
        """
        mat = np.array(
            [[np.nan if r is None else float(r) for r in row] for row in self.matrix], dtype=float
        ).reshape(len(self.names), len(self.names))
        return pd.DataFrame(mat, index=list(self.names), columns=list(self.names))


@dataclass
class Constants(_Record):
    """constants.json: the campaign's constants and how ``laws.fit.fit_campaign`` fitted them.

    Attributes
    ----------
    estimates : dict
        Name (:data:`CONSTANT_NAMES`) -> :class:`Estimate`; written as top-level keys. [-]
    correlation : Correlation or None
        Of the global fit's parameters. [-]
    fit_statistics, g_check, laws, method : dict
        The fit's statistics, the check of G against the constants, the law tests, the method. [-]
    tier : str or None
        "fast" or "accurate". [-]
    extra : dict
        Any other key, written back as read. [-]
    """

    estimates: dict = field(default_factory=dict)
    correlation: Correlation | None = None
    fit_statistics: dict = field(default_factory=dict)
    g_check: dict = field(default_factory=dict)
    laws: dict = field(default_factory=dict)
    method: dict = field(default_factory=dict)
    tier: str | None = None
    extra: dict = field(default_factory=dict)

    FILE: ClassVar[str] = "constants.json"

    def value(self, name):
        """Value of constant `name`, None when absent or undetermined.

        Parameters
        ----------
        name : str
            One of :data:`CONSTANT_NAMES`. [-]

        Returns
        -------
        value : float or None
            [unit of the constant]
        """
        e = self.estimates.get(name)
        return None if e is None else e.value

    def stderr(self, name):
        """Standard error of constant `name`, None when absent or undetermined.

        Returns
        -------
        stderr : float or None
            [unit of the constant]
        """
        e = self.estimates.get(name)
        return None if e is None else e.stderr

    def reason(self, name):
        """Why constant `name` is undetermined ("" when it is determined).

        Returns
        -------
        str
        """
        e = self.estimates.get(name)
        if e is None:
            return f"{name} is absent from {self.FILE}"
        return "" if e.value is not None else (e.reason or "not determined")

    def to_json(self):
        """Return the constants.json dict (the estimates as top-level keys).

        Returns
        -------
        dict
        """
        out = {
            **self.extra,
            **{n: e.to_json() for n, e in self.estimates.items()},
            "correlation": None if self.correlation is None else self.correlation.to_json(),
            "fit_statistics": self.fit_statistics,
            "g_check": self.g_check,
            "laws": self.laws,
            "method": self.method,
            "tier": self.tier,
        }
        return jsonable(out)

    @classmethod
    @fill_doc
    def from_json(cls, data, source=None):
        """Build from the constants.json dict.

        Parameters
        ----------
        %(record_json)s

        Returns
        -------
        Constants

        Raises
        ------
        ResultsError
            When `data` is not an object, or an estimate or the correlation is malformed.
        """
        source = source or cls.FILE
        data = _object(data, source)
        est = {
            n: Estimate.from_json(data[n], f"{source}: {n}") for n in CONSTANT_NAMES if n in data
        }
        corr = data.get("correlation")
        sections = {}
        for key in ("fit_statistics", "g_check", "laws", "method"):
            value = data.get(key) or {}
            sections[key] = dict(_object(value, f"{source}: field {key!r}"))
        rest = set(CONSTANT_NAMES) | {"correlation", "tier"} | set(sections)
        return cls(
            estimates=est,
            correlation=None
            if corr is None
            else Correlation.from_json(corr, f"{source}: correlation"),
            tier=data.get("tier"),
            extra={k: v for k, v in data.items() if k not in rest},
            **sections,
        )

    def _table(self):
        fs = self.fit_statistics or {}
        runs = (
            f", {fs['n_runs']} runs in {fs['n_groups']} groups"
            if fs.get("n_runs") is not None and fs.get("n_groups") is not None
            else ""
        )
        title = f"washfit Constants ({self.tier or 'unknown'} tier{runs})"
        rows = [
            (
                n,
                value_pm(e.value, e.stderr),
                e.unit or "1",
                "" if e.value is not None else (e.reason or "not determined"),
            )
            for n, e in self.estimates.items()
        ]
        header = ("constant", "value ± 1σ", "unit", "undetermined because")
        if not any(r[3] for r in rows):  # every one determined: no empty column
            header, rows = header[:3], [r[:3] for r in rows]
        return title, header, rows

    def __repr__(self):
        return text_table(*self._table())

    def _repr_html_(self):
        return html_table(*self._table())

    def basis_correlation(self):
        """Names and matrix (floats, null as 0) of the correlation, or (None, None) when absent.

        Returns
        -------
        tuple of (list of str, numpy.ndarray) or (None, None)
        """
        if self.correlation is None:
            return None, None
        M = self.correlation.array()
        return (list(self.correlation.names), M) if np.all(np.isfinite(M)) else (None, None)


# ------------------------------------------------------------------------------ stability.json


@dataclass
class StabilityReport(_Record):
    """stability.json: critical velocities and fastest modes (``model.stability.stability_report``).

    Attributes
    ----------
    status : str
        "ok" or "undetermined". [-]
    reason : str
        Why undetermined ("" when ok). [-]
    domain : dict
        ``velocity`` [m s⁻¹] and ``wavenumber`` [m⁻¹] ranges of validity.
    track_length : float
        Track length. [m]
    critical_velocity : list of dict
        Per plow mass: v_c and k* with their errors and status. [-]
    power_law : dict
        The fit v_c ∝ m^exponent. [-]
    fastest_modes : list of dict
        Per plow mass and velocity: k*, σ*. [-]
    outside_domain : list of dict
        Where an unstable branch lies outside the domain. [-]
    notes : list of str
        Remarks on how the constants were used. [-]
    constants_used : dict
        Name -> {value, stderr, unit}. [-]
    measured_critical_velocity : list of dict
        Per plow mass: v_c measured on the free runs' velocity ladder, with its 1-sigma interval
        (:func:`washfit.free.freeruns.measured_critical_velocity`). [-]
    measured_wavenumbers : list of dict
        Per free_flat run: k_exp against the predicted k_th on the track's modes. [-]
    campaign_range : dict or None
        ``velocity`` [m s⁻¹] and ``omega`` [rad s⁻¹] ranges of the runs the laws were fitted on. [-]
    fitted_region : dict or None
        Those runs' region in (v, ω, ⟨M⟩) (:mod:`washfit.laws.region`): scenes, n_runs, ranges,
        the hull of their (ln v, ln ω). [-]
    drift_test : dict or None
        The free runs' measured drift per lap against the model's -arg R / k and the campaign's
        chi-square (:func:`washfit.free.drift.drift_test`). [-]
    """

    status: str = "ok"
    reason: str = ""
    domain: dict = field(default_factory=dict)
    track_length: float | None = None
    critical_velocity: list = field(default_factory=list)
    power_law: dict = field(default_factory=dict)
    fastest_modes: list = field(default_factory=list)
    outside_domain: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    constants_used: dict = field(default_factory=dict)
    measured_critical_velocity: list = field(default_factory=list)
    measured_wavenumbers: list = field(default_factory=list)
    campaign_range: dict | None = None
    fitted_region: dict | None = None
    drift_test: dict | None = None
    extra: dict = field(default_factory=dict)

    FILE: ClassVar[str] = "stability.json"
    _REQUIRED: ClassVar[dict] = {"status": str, "critical_velocity": list, "domain": dict}

    def _table(self):
        measured = {_mass_key(m.get("plow_mass")): m for m in self.measured_critical_velocity}
        masses = [_mass_key(c.get("plow_mass")) for c in self.critical_velocity]
        masses += sorted(set(measured) - set(masses), key=lambda m: float(m or "nan"))
        predicted = {_mass_key(c.get("plow_mass")): c for c in self.critical_velocity}
        rows = []
        for m in masses:
            c, meas = predicted.get(m, {}), measured.get(m)
            rows.append(
                (
                    m or "—",
                    value_pm(c.get("v_c"), c.get("v_c_stderr")),
                    value_pm(c.get("k_star"), c.get("k_star_stderr")),
                    c.get("status", ""),
                    _measured(meas),
                )
            )
        header = ("m [kg]", "v_c [m s-1]", "k* [m-1]", "status", "v_c measured [m s-1]")
        notes = []
        e = (self.power_law or {}).get("exponent")
        if e is not None:
            notes.append(
                f"v_c ∝ m^{value_pm(e, self.power_law.get('exponent_stderr'))} over "
                f"{self.power_law.get('n_masses', '?')} masses"
            )
        if self.reason:
            notes.append(self.reason)
        return f"washfit StabilityReport (status {self.status})", header, rows, notes

    def __repr__(self):
        return text_table(*self._table())

    def _repr_html_(self):
        return html_table(*self._table())


def _mass_key(m):
    # A plow mass as the rows' key and cell: "0.25" [kg].
    try:
        return f"{float(m):g}"
    except (TypeError, ValueError):
        return ""


def _measured(entry):
    # A measured v_c with its 1-sigma interval, or its status when it is not a value.
    if not entry:
        return ""
    v, lo, hi = (_finite(entry.get(k)) for k in ("v_c", "v_c_low", "v_c_high"))
    if v is None:
        return str(entry.get("status", ""))
    interval = "" if lo is None or hi is None else f" [{lo:.4g}, {hi:.4g}]"
    return f"{v:.4g}{interval}"


# ------------------------------------------------------------------------------ summary.json


@dataclass
class Summary(_Record):
    """summary.json: what ``washfit analyze`` did (see :mod:`washfit.campaign.outputs`).

    Attributes
    ----------
    campaign, campaign_dir, out_dir : str
        The campaign's name and the folders. [-]
    counts : dict
        ok, warn, failed, total, analysed, from_cache, duplicates. [-]
    runs : list of dict
        Per run file: path, run_id, scene, status, reason, sha256, inputs, cached, elapsed. [-]
    stages : dict
        Per stage: status, elapsed [s], reason.
    settings : dict
        tier, executor, workers, scheduler, force, report. [-]
    command : list of str or None
        The command line. [-]
    versions : dict
        Of washfit, Python, the libraries, the platform. [-]
    inputs : dict
        Path -> sha256 of every input file. [-]
    ignored_files : list of str
        Files of the folder that are not part of a run. [-]
    started : str
        ISO time of the start. [-]
    elapsed_total : float
        Wall time. [s]
    """

    campaign: str = ""
    campaign_dir: str = ""
    out_dir: str = ""
    counts: dict = field(default_factory=dict)
    runs: list = field(default_factory=list)
    stages: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    command: list | None = None
    versions: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    ignored_files: list = field(default_factory=list)
    started: str = ""
    elapsed_total: float | None = None
    extra: dict = field(default_factory=dict)

    FILE: ClassVar[str] = "summary.json"
    _REQUIRED: ClassVar[dict] = {"counts": dict, "runs": list, "stages": dict, "settings": dict}


# ------------------------------------------------------------------------------ runs.csv


@dataclass
class RunRow:
    """One row of runs.csv: a run's identity, status and per-run results.

    Attributes
    ----------
    run_id, scene, status, reason : str
        Identity and outcome ("" when unknown). [-]
    file : str
        The run file, relative to the campaign folder. [-]
    values : dict
        Every other column (:data:`RUNS_COLUMNS` and the analysis' extras): numbers, text, or
        None for an empty cell. [column unit]
    """

    run_id: str = ""
    scene: str = ""
    status: str = ""
    reason: str = ""
    file: str = ""
    values: dict = field(default_factory=dict)

    _TEXT_FIELDS: ClassVar[tuple] = ("run_id", "scene", "status", "reason", "file")

    def to_dict(self):
        """Return the row as column -> value (text fields always present).

        Returns
        -------
        dict
        """
        return {**self.values, **{k: getattr(self, k) for k in self._TEXT_FIELDS}}

    @classmethod
    def from_dict(cls, row):
        """Build from column -> value (NaN and empty numeric cells become None).

        Returns
        -------
        RunRow
        """
        text = {k: "" if _blank(row.get(k)) else str(row.get(k)) for k in cls._TEXT_FIELDS}
        values = {
            str(k): (None if _blank(v) else _scalar(v))
            for k, v in row.items()
            if k not in cls._TEXT_FIELDS
        }
        return cls(**text, values=values)

    def __getitem__(self, key):
        return self.to_dict()[key]


def _blank(v):
    return v is None or (isinstance(v, float) and not math.isfinite(v)) or v is pd.NA


def _scalar(v):
    return v.item() if isinstance(v, np.generic) else v


def runs_frame(rows):
    """Build the runs table from rows, with :data:`RUNS_COLUMNS` first, ``file`` last.

    Parameters
    ----------
    rows : list of dict or RunRow
        Plain JSON rows (see :func:`washfit.campaign.outputs.normalize`). [-]

    Returns
    -------
    pandas.DataFrame
        Numeric columns float64 (int64 when every value is an integer), text columns str with
        "" for missing. The per-window lists of :data:`washfit.records.growth.FIELDS` are left
        out (they are the growth Dataset's).
    """
    rows = [r.to_dict() if isinstance(r, RunRow) else r for r in rows]
    # a free run's lists go to growth.nc (washfit.records.growth), one value per run stays here
    keys = set().union(*[r.keys() for r in rows]) - set(list_fields()) if rows else set()
    extras = sorted(keys - set(RUNS_COLUMNS) - set(_CONTRACT_COLUMNS) - set(_LAST))
    columns = RUNS_COLUMNS + [
        c for c in _CONTRACT_COLUMNS if c in keys or c in ("reason", "flags", "notes")
    ]
    columns += extras + _LAST
    return pd.DataFrame({c: _column(c, [r.get(c) for r in rows]) for c in columns}, columns=columns)


def _column(col, values):
    present = [v for v in values if v is not None and v != ""]
    numeric = bool(present) and all(
        isinstance(v, numbers.Real) and not isinstance(v, bool) for v in present
    )
    if col in TEXT_COLUMNS or not (numeric or not present):
        return pd.Series(["" if v is None else str(v) for v in values], dtype=object)
    if present and len(present) == len(values) and all(isinstance(v, int) for v in present):
        return pd.Series(values, dtype="int64")
    return pd.Series(
        [math.nan if v is None or v == "" else float(v) for v in values], dtype="float64"
    )


def rows_from_frame(table):
    """Return the rows of a runs table as :class:`RunRow` records.

    Parameters
    ----------
    table : pandas.DataFrame
        A runs table (:func:`runs_frame` or :func:`read_runs`). [-]

    Returns
    -------
    list of RunRow
    """
    return [RunRow.from_dict(r) for r in table.to_dict(orient="records")]


@fill_doc
def write_runs(path, rows):
    """Write runs.csv atomically and return its table.

    Parameters
    ----------
    path : pathlib.Path
        Destination. [-]
    rows : list of dict or RunRow
        The rows. [-]

    %(runs_csv_written)s
    """
    table = runs_frame(rows)
    write_text(path, table.to_csv(index=False, lineterminator="\n"))
    return table


def read_runs(path):
    """Read runs.csv: text columns str ("" for empty), numeric ones float or int.

    Parameters
    ----------
    path : str or path-like
        A runs.csv (or groups.csv, gcheck.csv) file. [-]

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    OSError
        When the file cannot be read.
    ValueError
        When it is not a CSV table (pandas' ParserError is one).
    """
    df = pd.read_csv(path, dtype={c: str for c in TEXT_COLUMNS if c != "file"})
    for col in TEXT_COLUMNS:
        if col in df.columns and col != "file":
            df[col] = df[col].fillna("")
    return df


# ------------------------------------------------------------------------------ washfit profiles

#: scans.csv (``washfit profiles``, one row per scan): column -> unit ("1" dimensionless, "" text).
SCAN_UNITS = {
    "file": "",
    "series": "",
    "lap": "1",
    "status": "",
    "reason": "",
    "track_length": "m",
    "dominant_mode": "1",
    "dominant_wavenumber": "m-1",
    "dominant_wavelength": "m",
    "dominant_amplitude": "m",
    "band_rms": "m",
    "total_rms": "m",
    "unevenness_rms": "m",
    "second_mode": "1",
    "near_tie": "",
    "seam_jump": "m",
    "coverage": "1",
    "flags": "",
    "velocity": "m s-1",
    "plow_mass": "kg",
    "noise_floor": "m",
    "second_power_ratio": "1",
    "n_band_modes": "1",
    "n_points": "1",
    "position_unit": "",
    "height_unit": "",
}
#: series.csv (one row per series of two scans or more): column -> unit.
SERIES_UNITS = {
    "series": "",
    "velocity": "m s-1",
    "plow_mass": "kg",
    "first_lap": "1",
    "last_lap": "1",
    "n_scans": "1",
    "sigma_band": "1",
    "sigma_band_stderr": "1",
    "sigma_mode": "1",
    "sigma_mode_stderr": "1",
    "wavelength_first": "m",
    "wavelength_last": "m",
    "fixed_modes": "",
    "flags": "",
    "sigma_band_rms": "1",
    "sigma_band_rms_stderr": "1",
    "dominant_mode": "1",
    "dominant_wavenumber": "m-1",
    "n_failed": "1",
    "track_length": "m",
    "wavelength_change": "m",
    "wavelength_change_modes": "1",
    "wavelength_change_spacing": "m",
    "wavelength_change_significant": "",
}
#: Their columns, in order (manifest columns carried through follow them).
SCAN_COLUMNS, SERIES_COLUMNS = list(SCAN_UNITS), list(SERIES_UNITS)
_SCAN_INTS = ("lap", "dominant_mode", "second_mode", "n_band_modes", "n_points")
_PROFILE_TEXT = (
    "file",
    "series",
    "status",
    "reason",
    "flags",
    "fixed_modes",
    "wavelength_change_significant",
    "position_unit",
    "height_unit",
)


def scans_table(rows):
    """Build scans.csv's table from rows (dicts), fixed columns first, then the others in order.

    Parameters
    ----------
    rows : list of dict
        One per scan: the keys of :data:`SCAN_UNITS` (missing ones empty) and manifest columns. [-]

    Returns
    -------
    pandas.DataFrame
        Whole-number columns as nullable integers, ``flags`` "" when empty.

    Raises
    ------
    ValueError
        When a whole-number column holds a fraction.
    """
    extra = []
    for r in rows:
        extra += [k for k in r if k not in SCAN_UNITS and k not in extra]
    frame = pd.DataFrame(
        [{c: r.get(c) for c in SCAN_COLUMNS + extra} for r in rows], columns=SCAN_COLUMNS + extra
    )
    for c in _SCAN_INTS:
        frame[c] = pd.to_numeric(frame[c]).astype("Int64")
    frame["flags"] = frame["flags"].fillna("")
    return frame


def series_table(rows):
    """Build series.csv's table from rows (dicts): :data:`SERIES_COLUMNS`, then the others.

    Parameters
    ----------
    rows : list of dict
        One per series (:func:`washfit.profiles.series.analyze_series`, plus manifest columns). [-]

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    ValueError
        Never for rows of the documented keys (pandas' errors pass through otherwise).
    """
    extra = []
    for r in rows:
        extra += [k for k in r if k not in SERIES_UNITS and k not in extra]
    return pd.DataFrame(rows, columns=SERIES_COLUMNS + extra)


def write_profile_table(path, frame):
    """Write scans.csv or series.csv atomically (8 significant digits).

    Parameters
    ----------
    path : pathlib.Path
    frame : pandas.DataFrame

    Raises
    ------
    OSError
        When the file cannot be written; a previous file is then intact.
    """
    write_text(path, frame.to_csv(index=False, float_format="%.8g", lineterminator="\n"))


def read_profile_table(path):
    """Read scans.csv or series.csv: text columns str ("" for empty), numbers float or int.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    pandas.DataFrame
        Empty (no columns) when the file holds no row and no header.

    Raises
    ------
    OSError
        When the file cannot be read.
    ValueError
        When it is not a CSV table.
    """
    path = Path(path)
    if path.stat().st_size <= 1:
        return pd.DataFrame()
    frame = pd.read_csv(path, dtype={c: str for c in _PROFILE_TEXT})
    for col in _PROFILE_TEXT:
        if col in frame.columns:
            frame[col] = frame[col].fillna("")
    return frame


@dataclass
class ProfilesSummary(_Record):
    """profiles.json: what ``washfit profiles`` read, found and decided.

    Attributes
    ----------
    washfit_version : str
    inputs, manifests : list of str
        What was given, and the manifests read. [-]
    counts : dict
        ok, warn, failed scans. [-]
    files : list of dict
        Per scan: file, series, lap, status, reason, sha256. [-]
    ignored : list of dict
        Files not read: file, reason. [-]
    notes : list of str
        Series without a growth rate, and why. [-]
    settings : dict
        band [m-1], units, track_length [m], n_bins, min_coverage, lap_pattern. [-]
    criteria : dict
        Each criterion in words. [-]
    units : dict
        scans.csv and series.csv: column -> unit. [-]
    out_dir : str
    """

    washfit_version: str = ""
    inputs: list = field(default_factory=list)
    manifests: list = field(default_factory=list)
    counts: dict = field(default_factory=dict)
    files: list = field(default_factory=list)
    ignored: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    criteria: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    out_dir: str = ""
    extra: dict = field(default_factory=dict)

    FILE: ClassVar[str] = "profiles.json"
    _REQUIRED: ClassVar[dict] = {
        "counts": dict,
        "files": list,
        "ignored": list,
        "settings": dict,
        "units": dict,
    }


@dataclass
class ProfileSpectra(_Record):
    """profiles_spectra.json: each series' first and last profile and their spectra (the report's).

    Attributes
    ----------
    band : list of float
        (KMIN, KMAX). [m-1]
    series : dict
        Name -> {fixed_modes, first, last}; a scan: file, lap, track_length [m], x [m],
        height [m], k [m-1], amplitude [m], dominant_mode, noise_floor [m].
    """

    band: list = field(default_factory=list)
    series: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    FILE: ClassVar[str] = "profiles_spectra.json"
    _REQUIRED: ClassVar[dict] = {"band": list, "series": dict}

    def write(self, path):
        """Write compact JSON atomically (arrays for the figures, not for reading by eye).

        Raises
        ------
        OSError
            When the file cannot be written; a previous file is then intact.
        """
        write_json(path, self.to_json(), indent=None, separators=(",", ":"))
