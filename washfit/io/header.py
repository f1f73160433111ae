"""A typed per-channel header (neo-rawio style) and the raw run every reader returns.

Every reader turns its file into a :class:`RawRun`: the run properties as the file holds them, one
:class:`ChannelHeader` per channel (name, unit, slope, offset, rate, error level, physical unit)
and the channels' raw volts. :func:`washfit.io.canonical.build_dataset` does the rest, the same
for every format. LabVIEW unit strings ("Volts", "Newtons", "Millimeters") map here to UDUNITS
strings and a factor to SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from washfit.records import schema

__all__ = ["ERROR_LEVEL_TOLERANCE", "UNITS", "ChannelHeader", "RawRun", "to_udunits"]

#: Half-width of the band around a telemeter's error level read as "no reading": the rig
#: digitises the level within a few millivolts of its nominal value. [V]
ERROR_LEVEL_TOLERANCE = 0.010

# Case-sensitive symbols first (mN is not MN), then case-insensitive words.
_SYMBOLS = {
    "V": ("V", 1.0),
    "mV": ("V", 1e-3),
    "uV": ("V", 1e-6),
    "µV": ("V", 1e-6),
    "kV": ("V", 1e3),
    "N": ("N", 1.0),
    "mN": ("N", 1e-3),
    "kN": ("N", 1e3),
    "m": ("m", 1.0),
    "mm": ("m", 1e-3),
    "cm": ("m", 1e-2),
    "um": ("m", 1e-6),
    "µm": ("m", 1e-6),
    "μm": ("m", 1e-6),
    "km": ("m", 1e3),
    "rad": ("rad", 1.0),
    "mrad": ("rad", 1e-3),
    "deg": ("rad", math.pi / 180),
    "°": ("rad", math.pi / 180),
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "Hz": ("Hz", 1.0),
    "kHz": ("Hz", 1e3),
    "kg": ("kg", 1.0),
    "g": ("kg", 1e-3),
    "1": ("1", 1.0),
    "": ("1", 1.0),
    "-": ("1", 1.0),
    "degC": ("degC", 1.0),
    "°C": ("degC", 1.0),
    "K": ("K", 1.0),
    "Pa": ("Pa", 1.0),
    "A": ("A", 1.0),
}
_WORDS = {
    "volt": ("V", 1.0),
    "volts": ("V", 1.0),
    "millivolt": ("V", 1e-3),
    "millivolts": ("V", 1e-3),
    "newton": ("N", 1.0),
    "newtons": ("N", 1.0),
    "millinewton": ("N", 1e-3),
    "millinewtons": ("N", 1e-3),
    "kilonewton": ("N", 1e3),
    "kilonewtons": ("N", 1e3),
    "meter": ("m", 1.0),
    "meters": ("m", 1.0),
    "metre": ("m", 1.0),
    "metres": ("m", 1.0),
    "millimeter": ("m", 1e-3),
    "millimeters": ("m", 1e-3),
    "millimetre": ("m", 1e-3),
    "millimetres": ("m", 1e-3),
    "centimeter": ("m", 1e-2),
    "centimeters": ("m", 1e-2),
    "micrometer": ("m", 1e-6),
    "micrometers": ("m", 1e-6),
    "microns": ("m", 1e-6),
    "radian": ("rad", 1.0),
    "radians": ("rad", 1.0),
    "milliradians": ("rad", 1e-3),
    "degree": ("rad", math.pi / 180),
    "degrees": ("rad", math.pi / 180),
    "second": ("s", 1.0),
    "seconds": ("s", 1.0),
    "hertz": ("Hz", 1.0),
    "kilogram": ("kg", 1.0),
    "kilograms": ("kg", 1.0),
    "gram": ("kg", 1e-3),
    "grams": ("kg", 1e-3),
    "none": ("1", 1.0),
    "unitless": ("1", 1.0),
    "dimensionless": ("1", 1.0),
    "deg c": ("degC", 1.0),
    "degrees celsius": ("degC", 1.0),
    "celsius": ("degC", 1.0),
    "kelvin": ("K", 1.0),
    "pascal": ("Pa", 1.0),
    "pascals": ("Pa", 1.0),
    "amps": ("A", 1.0),
}

#: Every unit string the readers understand: string -> (UDUNITS string, factor to it).
UNITS = {**_SYMBOLS, **_WORDS}


def to_udunits(unit):
    """Map a unit string as LabVIEW or a lab writes it to a UDUNITS string and a factor.

    Parameters
    ----------
    unit : str
        E.g. ``"Volts"``, ``"Newtons"``, ``"mm"``, ``"Degrees"``.

    Returns
    -------
    (str, float) or None
        The UDUNITS string of the SI (or SI-derived) unit and the factor that converts a value
        in `unit` to it; None when the string is unknown.
    """
    if not isinstance(unit, str):
        return None
    text = unit.strip()
    if text in _SYMBOLS:
        return _SYMBOLS[text]
    return _WORDS.get(text.lower())


def _num(value):
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    return None


@dataclass(frozen=True)
class ChannelHeader:
    """What a channel's header says: doubles as the schema of a channel.

    Attributes
    ----------
    name : str
        Channel name (``force_a``, ``telemeter_front``, ...).
    unit : str
        Unit of the raw samples (``unit_string``, "V").
    slope : float
        Calibration slope: physical = slope * volts + offset. [physical unit / V]
    offset : float
        Calibration offset. [physical unit]
    rate : float or None
        Sampling rate, 1 / wf_increment (None when the file has no timing, e.g. CSV). [Hz]
    start : float or None
        Time of the first sample, wf_start_offset. [s]
    error_level : float or None
        Voltage the sensor outputs when it has no valid reading. [V]
    physical_unit : str
        Unit of slope * volts + offset as the file writes it ("Newtons").
    si_unit : str or None
        UDUNITS string of the SI unit (None when `physical_unit` is unknown).
    si_factor : float
        Factor from `physical_unit` to `si_unit`. [1]
    extra : dict
        Every other channel property, carried along.
    """

    name: str
    unit: str
    slope: float
    offset: float
    rate: float | None
    start: float | None
    error_level: float | None
    physical_unit: str
    si_unit: str | None
    si_factor: float = 1.0
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_properties(cls, name, props, need_timing=False):
        """Build a header from a channel's properties, collecting every problem.

        Parameters
        ----------
        name : str
            Channel name.
        props : dict
            The channel's properties (TDMS channel properties or the sidecar's entry).
        need_timing : bool, default False
            Require ``wf_increment`` and ``wf_start_offset``.

        Notes
        -----
        For a channel of the rig (``washfit.records.schema.channel_spec``) an unknown physical unit,
        or one of another dimension than the schema's, is a problem; an extra channel with an
        unknown unit is kept in the unit it has (the reader flags it).

        Returns
        -------
        header : ChannelHeader or None
            None when the problems leave no usable header.
        problems : list of str
            Each naming the channel and property, what was expected and what was found.
        """
        props = dict(props)
        spec = schema.channel_spec(name)
        problems = schema.channel_header_problems(
            name,
            props,
            need_error_level=bool(spec and spec["needs_error_level"]),
            need_timing=need_timing,
        )
        slope = _num(props.get("calibration_slope"))
        offset = _num(props.get("calibration_offset"))
        phys = props.get("physical_unit")
        inc = _num(props.get("wf_increment"))
        start = _num(props.get("wf_start_offset"))
        err = _num(props.get("error_level"))
        mapped = to_udunits(phys) if isinstance(phys, str) else None
        if isinstance(phys, str) and spec is not None:
            if mapped is None:
                problems.append(
                    f"channel '{name}' property 'physical_unit': expected a unit convertible to "
                    f"{spec['physical_unit']!r}, found {phys!r} (unknown unit)"
                )
            elif mapped[0] != spec["physical_unit"]:
                problems.append(
                    f"channel '{name}' property 'physical_unit': expected a unit convertible to "
                    f"{spec['physical_unit']!r}, found {phys!r} ({mapped[0]})"
                )
        for key, value in (
            ("calibration_slope", slope),
            ("calibration_offset", offset),
            ("wf_increment", inc),
            ("wf_start_offset", start),
            ("error_level", err),
        ):
            if value is not None and not math.isfinite(value):
                problems.append(
                    f"channel '{name}' property '{key}': expected a finite number, found {value!r}"
                )
        if slope is None or offset is None or not isinstance(phys, str):
            return None, list(dict.fromkeys(problems))
        known = {
            "wf_increment",
            "wf_start_offset",
            "unit_string",
            "calibration_slope",
            "calibration_offset",
            "physical_unit",
            "error_level",
        }
        extra = {k: v for k, v in props.items() if k not in known}
        header = cls(
            name=name,
            unit=str(props.get("unit_string", "V")),
            slope=slope,
            offset=offset,
            rate=(1.0 / inc) if inc and inc > 0 else None,
            start=start,
            error_level=err,
            physical_unit=phys,
            si_unit=mapped[0] if mapped else None,
            si_factor=mapped[1] if mapped else 1.0,
            extra=extra,
        )
        return header, list(dict.fromkeys(problems))

    @property
    def increment(self):
        """Sampling interval, wf_increment (None when unknown). [s]"""
        return None if self.rate is None else 1.0 / self.rate

    def to_physical(self, volts):
        """Calibrated samples in SI units: si_factor * (slope * volts + offset).

        Parameters
        ----------
        volts : array_like
            Raw samples. [V]

        Returns
        -------
        numpy.ndarray
            float64, in `si_unit` (or `physical_unit` when that is unknown). [si_unit]
        """
        v = np.asarray(volts, dtype=float)
        return self.si_factor * (self.slope * v + self.offset)

    def error_mask(self, volts, tolerance=ERROR_LEVEL_TOLERANCE):
        """Samples at the error level (no valid reading).

        Parameters
        ----------
        volts : array_like
            Raw samples. [V]
        tolerance : float, default ERROR_LEVEL_TOLERANCE
            Half-width of the band around the error level. [V]

        Returns
        -------
        numpy.ndarray of bool
            All False when the channel has no error level.
        """
        v = np.asarray(volts, dtype=float)
        if self.error_level is None:
            return np.zeros(v.shape, dtype=bool)
        with np.errstate(invalid="ignore"):
            return np.abs(v - self.error_level) <= tolerance

    def calibration(self):
        """The channel's calibration as stored in the dataset's ``calibrations`` attr.

        Returns
        -------
        dict
            slope, offset, physical_unit, error_level, unit, si_unit, si_factor, start, rate and
            every extra property (JSON-able).
        """
        out = {
            "slope": self.slope,
            "offset": self.offset,
            "physical_unit": self.physical_unit,
            "error_level": self.error_level,
            "unit": self.unit,
            "si_unit": self.si_unit,
            "si_factor": self.si_factor,
            "wf_start_offset": self.start,
            "wf_increment": self.increment,
        }
        for k, v in self.extra.items():
            out.setdefault(str(k), _jsonable(v))
        return out


def _jsonable(value):
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    return str(value)


@dataclass
class RawRun:
    """A run as a reader found it, before calibration.

    Attributes
    ----------
    path : pathlib.Path
        The file read.
    reader : str
        ``"tdms"`` or ``"csv"``.
    properties : dict
        Run properties as in the file.
    headers : dict of str to ChannelHeader
        One per usable channel.
    volts : dict of str to numpy.ndarray
        Raw samples per channel, all of one length. [V]
    time : numpy.ndarray or None
        Explicit time of the samples (CSV); None when it follows from the headers. [s]
    sha256 : str
        Hex digest of the file.
    problems : list of str
        Header problems found by the reader (raised together with the schema's).
    qc_flags : list of str
        Flags set by the reader (``"cropped"``, ``"truncated"``, ...).
    cropped_samples : int
        Samples dropped to bring the channels to one length.
    extra_attrs : dict
        Reader-specific provenance (e.g. the sidecar's sha256).
    """

    path: Path
    reader: str
    properties: dict
    headers: dict
    volts: dict
    time: np.ndarray | None = None
    sha256: str = ""
    problems: list = field(default_factory=list)
    qc_flags: list = field(default_factory=list)
    cropped_samples: int = 0
    extra_attrs: dict = field(default_factory=dict)
