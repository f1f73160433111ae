"""Fixtures every test folder shares: the repository's paths, raw rig files, lock-in records and
the references of the paper's sigma(k).

The tests are laid out like the package: ``tests/<stage>/`` holds the tests of ``washfit.<stage>``
(``washfit.STAGES``), a few whole-pipeline tests stay here. The folders have no ``__init__.py``:
pytest imports each test file by its base name ("prepend" import mode, its default), so **a test
file's base name must be unique across tests/** (pytest stops with "import file mismatch"
otherwise). Nothing in tests/ is imported by a test: what tests share comes from the fixtures of
this file and of each folder's ``conftest.py``:

=====================  ========  ===============================================================
fixture                scope     what it gives
=====================  ========  ===============================================================
``repo_root``          session   the repository (pathlib.Path)
``example_campaign``   session   ``synthetic_data/example_campaign``, the shipped runs (read only)
``example_config``     session   ``synthetic_data/example_campaign.toml``, its config
``rigfiles``           session   the rig-file writers and their truth (``rigfiles.make_run`` ...)
``rig_file``           function  ``rig_file("r.tdms", scene, **kw)``: a raw run in ``tmp_path``
``rig_scene``          function  parametrizes a test over the four scenes the writers know
``stage_run``          session   ``stage_run(scene, H=..., chi=..., seed=...)``: a canonical
                                 dataset of a stage scene with known H (or G) and chi
``ar1``                session   ``ar1(rng, n, a, sigma_e, shape=())``: AR(1) noise
``ar1_white_equiv``    session   the white-noise variance of AR(1) noise's density at omega
``sigma_decimal``      session   eq. growth as printed, in many-digit decimal arithmetic
``sigma_naive``        session   eq. growth as printed, in float64
=====================  ========  ===============================================================

tests/demod/conftest.py adds the lap-aware noise estimate the fast tier replaced
(``reference_noise_dft``), tests/report/conftest.py the hand-written results folder of the report
tests, tests/campaign/conftest.py the TDMS runs of the paper's model that ``washfit analyze`` is
tested on.

Raw rig files
-------------

Tiny, valid raw runs of every scene: TDMS (npTDMS) and CSV + JSON, with known truth::

    def test_x(rig_file, rigfiles):
        path = rig_file("r1.tdms", "imposed_flat", duration=2.0)
        path = rigfiles.write_csv_run(folder / "r1.csv", "free_growth", velocity=1.0)
        truth = rigfiles.make_run("imposed_flat")["truth"]

Every writer takes the same keywords (see :func:`make_run`): any run property as a keyword
(``velocity=0.5``, ``run_id="x"``, extra ones too), ``drop_properties``, ``drop_channels``,
``channel_overrides`` ({channel: {property: value}}), ``extra_channels``, ``dropouts``,
``start_offsets``, ``noise``, ``seed``, ``duration``, ``first_pulse``, ``phase``.

The signals are analytic, in the plow tip's frame (see :func:`truth`):

- ``imposed_flat``: y = A cos(w tau + phase), tau = t - first_pulse, w = v k; bed ahead 0; bed
  behind chi y; lift = mu <M> g + Re(H A e^{i(w tau + phase)}).
- ``rippled_horizontal``: y = 0; bed ahead A cos(w tau + phase); bed behind 0;
  lift = mu <M> g + Re(G A e^{i(w tau + phase)}).
- ``free_growth``: y = A e^{s tau} cos(w tau + phase), s = sigma v / L; bed behind chi y; bed ahead
  chi y(t - L / v); angle = arcsin(y / arm_length).
- ``free_flat``: y = sum of three track modes (j = 10, 25, 40); beds as in free_growth.

H and G follow the paper's model with the contract's constants (:data:`CONSTANTS`). The
telemeters record the bed at their own spots, i.e. front(t) = bed_ahead(t + d_front / v) and
rear(t) = bed_behind(t - d_rear / v), as distances D0 - h. Lap pulses are 5 V, 20 ms, with
2-sample linear edges so that the 2.5 V crossing interpolates exactly to the pulse time.
"""

from __future__ import annotations

import json
import math
import struct
from decimal import Decimal, localcontext
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from washfit.core.glossary import G

ROOT = Path(__file__).resolve().parents[1]

# ------------------------------------------------------------------------------ the repository


@pytest.fixture(scope="session")
def repo_root():
    """The repository's root folder."""
    return ROOT


@pytest.fixture(scope="session")
def example_campaign():
    """The shipped example campaign's folder (``synthetic_data/example_campaign``): read only."""
    return ROOT / "synthetic_data" / "example_campaign"


@pytest.fixture(scope="session")
def example_config():
    """The shipped example campaign's config (``synthetic_data/example_campaign.toml``)."""
    return ROOT / "synthetic_data" / "example_campaign.toml"


# ------------------------------------------------------------------------------- raw rig files

SCENES = ("imposed_flat", "rippled_horizontal", "free_growth", "free_flat")

#: The paper's constants (docs/physics.md), truth of the analytic signals.
CONSTANTS = {"mu": 0.56, "chi": 0.9, "B0": 560.0, "C0": 0.087, "v0": 0.10, "rho": 180.0, "g": 9.81}

#: Growth rate per lap of the free_growth signal. [1]
SIGMA = 0.05

#: Telemeter distance to the flat bed. [m]
D0 = 0.15

#: Channel properties of the rig as the TDMS writer stores them (physical = slope * V + offset).
CHANNELS = {
    "force_a": {"calibration_slope": 2.0, "calibration_offset": 0.1, "physical_unit": "Newtons"},
    "force_b": {"calibration_slope": 2.5, "calibration_offset": -0.05, "physical_unit": "Newtons"},
    "stage_command": {
        "calibration_slope": 1e-3,
        "calibration_offset": 0.0,
        "physical_unit": "Meters",
    },
    "telemeter_front": {
        "calibration_slope": 0.01,
        "calibration_offset": 0.1,
        "physical_unit": "Meters",
        "error_level": 10.0,
    },
    "telemeter_rear": {
        "calibration_slope": 0.01,
        "calibration_offset": 0.1,
        "physical_unit": "Meters",
        "error_level": 10.0,
    },
    "angle": {"calibration_slope": 0.01, "calibration_offset": 0.0, "physical_unit": "Radians"},
    "lap_index": {"calibration_slope": 1.0, "calibration_offset": 0.0, "physical_unit": "Volts"},
}

_SCENE_CHANNELS = {
    "imposed_flat": [
        "force_a",
        "force_b",
        "stage_command",
        "telemeter_front",
        "telemeter_rear",
        "lap_index",
    ],
    "rippled_horizontal": [
        "force_a",
        "force_b",
        "stage_command",
        "telemeter_front",
        "telemeter_rear",
        "lap_index",
    ],
    "free_growth": ["angle", "telemeter_front", "telemeter_rear", "lap_index"],
    "free_flat": ["angle", "telemeter_front", "telemeter_rear", "lap_index"],
}

_FREE_FLAT_MODES = ((10, 2e-4, 0.1), (25, 1e-4, 1.3), (40, 5e-5, 2.2))  # (j, amplitude [m], phase)


def default_properties(scene="imposed_flat", **overrides):
    """Run properties of a valid run of `scene`, with `overrides` applied (extras allowed).

    Parameters
    ----------
    scene : str
        One of :data:`SCENES` (any string is accepted, to write invalid runs).
    **overrides
        Property values.

    Returns
    -------
    dict
    """
    props = {
        "run_id": f"test_{scene}",
        "campaign": "tests",
        "scene": scene,
        "velocity": 0.3,
        "track_length": 5.0,
        "plow_width": 0.145,
        "plow_angle": 45.0,
        "telemeter_front_offset": 0.05,
        "telemeter_rear_offset": 0.04,
        "sample_rate": 1000.0,
    }
    if scene in ("imposed_flat", "rippled_horizontal"):
        props.update(plowed_mass=0.58, excitation_amplitude=1e-3, excitation_wavenumber=20.0)
    elif scene == "free_growth":
        props.update(
            velocity=1.0,
            plow_mass=0.25,
            arm_length=0.5,
            excitation_amplitude=1e-3,
            excitation_wavenumber=2 * math.pi * 16 / 5.0,
        )
    elif scene == "free_flat":
        props.update(velocity=1.0, plow_mass=0.25, arm_length=0.5)
    props.update(overrides)
    return props


def default_channels(scene="imposed_flat"):
    """Channel properties of the channels a run of `scene` records (a fresh copy).

    Returns
    -------
    dict of str to dict
    """
    names = _SCENE_CHANNELS.get(scene, _SCENE_CHANNELS["imposed_flat"])
    return {n: dict(CHANNELS[n]) for n in names}


def transfer_truth(properties):
    """Exact H, G and chi of the analytic stage-scene signals.

    Parameters
    ----------
    properties : dict
        Run properties (velocity, plowed_mass, excitation_wavenumber).

    Returns
    -------
    dict
        ``H``, ``G`` [N m-1] (complex), ``chi`` [1], ``mean_lift`` [N], ``omega`` [rad s-1].
    """
    c0 = CONSTANTS
    v = float(properties["velocity"])
    k = float(properties.get("excitation_wavenumber", 20.0))
    mass = float(properties.get("plowed_mass", 0.58))
    w = v * k
    p = c0["mu"] * c0["g"] * c0["rho"] * c0["chi"]
    b = c0["B0"] * v
    c = c0["C0"] * mass * p * v / (v + c0["v0"]) ** 2
    return {
        "H": complex(-b, p * v / w - c * w),
        "G": complex(b, c * w - p * v / (c0["chi"] * w)),
        "chi": c0["chi"],
        "mean_lift": c0["mu"] * mass * c0["g"],
        "omega": w,
    }


def truth(scene, properties, time, first_pulse=0.25, phase=0.3):
    """The analytic signals of a run in the plow tip's frame.

    Parameters
    ----------
    scene : str
        Scene.
    properties : dict
        Run properties.
    time : array_like
        Times. [s]
    first_pulse : float, default 0.25
        Time of the first lap pulse (x = 0). [s]
    phase : float, default 0.3
        Phase of the excitation at the first pulse. [rad]

    Returns
    -------
    dict of str to numpy.ndarray
        ``plow_height`` [m], ``bed_ahead`` [m], ``bed_behind`` [m], ``lift`` [N] (stage scenes),
        ``angle`` [rad] (free scenes), ``x`` [m], ``lap`` [1].
    """
    t = np.asarray(time, dtype=float)
    v = float(properties["velocity"])
    length = float(properties["track_length"])
    tau = t - first_pulse
    chi = CONSTANTS["chi"]
    out = {}
    if scene in ("imposed_flat", "rippled_horizontal"):
        tr = transfer_truth(properties)
        a = float(properties["excitation_amplitude"])
        z = a * np.exp(1j * (tr["omega"] * tau + phase))
        if scene == "imposed_flat":
            y = z.real
            out.update(
                plow_height=y,
                bed_ahead=np.zeros_like(t),
                bed_behind=chi * y,
                lift=tr["mean_lift"] + (tr["H"] * z).real,
            )
        else:
            out.update(
                plow_height=np.zeros_like(t),
                bed_ahead=z.real,
                bed_behind=np.zeros_like(t),
                lift=tr["mean_lift"] + (tr["G"] * z).real,
            )
    else:

        def height(tt):
            tt = tt - first_pulse
            if scene == "free_growth":
                a = float(properties["excitation_amplitude"])
                w = v * float(properties["excitation_wavenumber"])
                return a * np.exp(SIGMA * v / length * tt) * np.cos(w * tt + phase)
            y = np.zeros_like(tt)
            for j, amp, ph in _FREE_FLAT_MODES:
                y = y + amp * np.cos(2 * math.pi * j / length * v * tt + ph)
            return y

        y = height(t)
        out.update(
            plow_height=y,
            bed_behind=chi * y,
            bed_ahead=chi * height(t - length / v),
            angle=np.arcsin(y / float(properties["arm_length"])),
        )
    out["x"] = np.mod(v * tau, length)
    period = length / v
    out["lap"] = np.where(tau >= 0, np.floor(tau / period) + 1, 0).astype(np.int32)
    return out


def _lap_pulse(t, first_pulse, period, dt, width=0.02):
    u = np.mod(t - first_pulse + period / 2, period) - period / 2
    rise = np.clip(u / (2 * dt) + 0.5, 0.0, 1.0)
    fall = np.clip((u - width) / (2 * dt) + 0.5, 0.0, 1.0)
    return 5.0 * (rise - fall)


def make_run(
    scene="imposed_flat",
    *,
    duration=2.0,
    drop_properties=(),
    drop_channels=(),
    channel_overrides=None,
    extra_channels=None,
    dropouts=(),
    start_offsets=None,
    noise=0.0,
    seed=0,
    first_pulse=0.25,
    phase=0.3,
    **property_overrides,
):
    """Properties, channel properties and volts of a run (what the writers write).

    Parameters
    ----------
    scene : str, default "imposed_flat"
        Scene.
    duration : float, default 2.0
        Record length. [s]
    drop_properties : iterable of str
        Run properties to leave out.
    drop_channels : iterable of str
        Channels to leave out.
    channel_overrides : dict, optional
        {channel: {property: value}}; a value of None removes the property.
    extra_channels : dict, optional
        {name: {"volts": array or float, **channel properties}}; default properties are slope 1,
        offset 0, physical unit "Volts", and a 3 Hz sine of 1 V.
    dropouts : iterable of (channel, t_start, t_stop)
        Spans where the channel sits at its error level (with a +-2 mV jitter). [s]
    start_offsets : dict, optional
        {channel: wf_start_offset}; the channel is then sampled at those times. [s]
    noise : float, default 0.0
        Standard deviation of white noise added to every channel but lap_index. [V]
    seed : int, default 0
        Seed of the noise.
    first_pulse : float, default 0.25
        Time of the first lap pulse. [s]
    phase : float, default 0.3
        Phase of the excitation at the first pulse. [rad]
    **property_overrides
        Run property values (extra ones allowed).

    Returns
    -------
    dict
        ``properties``, ``channels`` ({name: properties, with wf_increment, wf_start_offset and
        unit_string}), ``time`` [s], ``volts`` ({name: array}) and ``truth`` (:func:`truth` on
        the common time).
    """
    props = default_properties(scene, **property_overrides)
    for key in drop_properties:
        props.pop(key, None)
    fs = (
        float(props.get("sample_rate", 1000.0))
        if isinstance(props.get("sample_rate"), (int, float))
        else 1000.0
    )
    if not fs > 0:
        fs = 1000.0
    dt = 1.0 / fs
    n = round(duration * fs)
    t_common = np.arange(n) * dt
    sig_scene = (
        scene if scene in SCENES else "imposed_flat"
    )  # an unknown scene records imposed_flat's signals
    # The signals follow the properties where those are sane; invalid ones (written to test the
    # reader's errors) leave the default signals.
    sig_props = default_properties(sig_scene)
    for k, val in props.items():
        if isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val):
            if k in ("velocity", "track_length") and not 1e-3 <= val <= 1e3:
                continue
            sig_props[k] = val
    v = float(sig_props["velocity"])
    length = float(sig_props["track_length"])
    channels = default_channels(scene)
    start_offsets = dict(start_offsets or {})
    rng = np.random.default_rng(seed)
    volts = {}
    for name, cprops in channels.items():
        t0 = float(start_offsets.get(name, 0.0))
        t = t0 + t_common
        sig = truth(sig_scene, sig_props, t, first_pulse, phase)
        if name in ("force_a", "force_b"):
            phys = (0.6 if name == "force_a" else 0.4) * sig["lift"]
        elif name == "stage_command":
            phys = sig["plow_height"]
        elif name == "telemeter_front":
            d = float(sig_props["telemeter_front_offset"])
            phys = D0 - truth(sig_scene, sig_props, t + d / v, first_pulse, phase)["bed_ahead"]
        elif name == "telemeter_rear":
            d = float(sig_props["telemeter_rear_offset"])
            phys = D0 - truth(sig_scene, sig_props, t - d / v, first_pulse, phase)["bed_behind"]
        elif name == "angle":
            phys = sig["angle"]
        elif name == "lap_index":
            phys = _lap_pulse(t, first_pulse, length / v, dt)
        volts[name] = (phys - cprops["calibration_offset"]) / cprops["calibration_slope"]
        if noise and name != "lap_index":
            volts[name] = volts[name] + noise * rng.standard_normal(n)
        cprops.update(wf_increment=dt, wf_start_offset=t0, unit_string="V")
    for name, spec in (extra_channels or {}).items():
        spec = dict(spec)
        values = spec.pop("volts", None)
        if values is None:
            values = np.sin(2 * math.pi * 3.0 * t_common)
        volts[name] = np.broadcast_to(np.asarray(values, dtype=float), (n,)).copy()
        cprops = {
            "calibration_slope": 1.0,
            "calibration_offset": 0.0,
            "physical_unit": "Volts",
            "wf_increment": dt,
            "wf_start_offset": 0.0,
            "unit_string": "V",
        }
        cprops.update(spec)
        channels[name] = cprops
    for name, start, stop in dropouts:
        level = channels[name]["error_level"]
        sel = (t_common >= start) & (t_common < stop)
        volts[name][sel] = level + 0.002 * np.sin(np.arange(sel.sum()))
    for name, over in (channel_overrides or {}).items():
        for key, value in over.items():
            if value is None:
                channels[name].pop(key, None)
            else:
                channels[name][key] = value
    for name in drop_channels:
        channels.pop(name, None)
        volts.pop(name, None)
    return {
        "properties": props,
        "channels": channels,
        "time": t_common,
        "volts": volts,
        "truth": truth(sig_scene, sig_props, t_common, first_pulse, phase),
    }


def write_tdms_run(path, scene="imposed_flat", *, segments=1, run=None, lengths=None, **kwargs):
    """Write a run as LabVIEW TDMS (npTDMS): root properties, group ``daq``, one channel each.

    Parameters
    ----------
    path : str or path-like
        Destination ``.tdms``.
    scene : str, default "imposed_flat"
        Scene.
    segments : int, default 1
        Write the data in this many TDMS segments (as LabVIEW does while it records).
    run : dict, optional
        A :func:`make_run` result to write instead of making one.
    lengths : dict, optional
        {channel: n}: keep only the first n samples of that channel (ragged channels).
    **kwargs
        Passed to :func:`make_run`.

    Returns
    -------
    pathlib.Path
        `path`.
    """
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    path = Path(path)
    run = run or make_run(scene, **kwargs)
    volts = {k: v[: (lengths or {}).get(k, v.size)] for k, v in run["volts"].items()}
    n = max((v.size for v in volts.values()), default=0)
    bounds = np.linspace(0, n, segments + 1).astype(int)
    with TdmsWriter(str(path)) as writer:
        for s in range(segments):
            lo, hi = bounds[s], bounds[s + 1]
            objects = []
            if s == 0:
                objects += [RootObject(properties=run["properties"]), GroupObject("daq")]
            for name, values in volts.items():
                chunk = values[lo:hi]
                objects.append(
                    ChannelObject(
                        "daq", name, chunk, properties=run["channels"][name] if s == 0 else {}
                    )
                )
            writer.write_segment(objects)
    return path


def _tdms_string(text):
    raw = text.encode("utf-8")
    return struct.pack("<I", len(raw)) + raw


def _tdms_properties(props):
    out = struct.pack("<I", len(props))
    for key, value in props.items():
        out += _tdms_string(str(key))
        if isinstance(value, bool):
            out += struct.pack("<IB", 0x21, int(value))
        elif isinstance(value, int):
            out += struct.pack("<Ii", 3, value)
        elif isinstance(value, float):
            out += struct.pack("<Id", 10, value)
        else:
            out += struct.pack("<I", 0x20) + _tdms_string(str(value))
    return out


def write_tdms_interleaved(path, scene="imposed_flat", *, run=None, **kwargs):
    """Write a run as one TDMS segment with interleaved float64 data, as DAQmx logging does.

    npTDMS writes only contiguous data, so this writer builds the segment by hand (TDMS 2.0:
    lead-in, metadata with root, group and channel objects, then one row of all channels per
    sample).

    Parameters
    ----------
    path : str or path-like
        Destination ``.tdms``.
    scene : str, default "imposed_flat"
        Scene.
    run : dict, optional
        A :func:`make_run` result to write instead of making one.
    **kwargs
        Passed to :func:`make_run`.

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    run = run or make_run(scene, **kwargs)
    names = list(run["volts"])
    n = len(run["volts"][names[0]])
    meta = struct.pack("<I", 2 + len(names))
    meta += _tdms_string("/") + struct.pack("<I", 0xFFFFFFFF) + _tdms_properties(run["properties"])
    meta += _tdms_string("/'daq'") + struct.pack("<I", 0xFFFFFFFF) + _tdms_properties({})
    for name in names:
        meta += _tdms_string(f"/'daq'/'{name}'") + struct.pack("<IIIQ", 20, 10, 1, n)
        meta += _tdms_properties(run["channels"][name])
    data = np.column_stack([run["volts"][k] for k in names]).astype("<f8").tobytes()
    toc = (
        (1 << 1) | (1 << 2) | (1 << 3) | (1 << 5)
    )  # metadata, new object list, raw data, interleaved
    lead = b"TDSm" + struct.pack("<IIQQ", toc, 4713, len(meta) + len(data), len(meta))
    path.write_bytes(lead + meta + data)
    return path


def write_csv_run(path, scene="imposed_flat", *, sidecar=True, run=None, **kwargs):
    """Write a run as the rig's text export: ``RUN.csv`` (time, then volts) + ``RUN.json``.

    Parameters
    ----------
    path : str or path-like
        Destination ``.csv``; the sidecar goes to the same name with ``.json``.
    scene : str, default "imposed_flat"
        Scene.
    sidecar : bool, default True
        Write the JSON sidecar.
    run : dict, optional
        A :func:`make_run` result to write instead of making one.
    **kwargs
        Passed to :func:`make_run`.

    Returns
    -------
    pathlib.Path
        `path` (the CSV).
    """
    path = Path(path)
    run = run or make_run(scene, **kwargs)
    names = list(run["volts"])
    table = np.column_stack([run["time"]] + [run["volts"][k] for k in names])
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(["time"] + names) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.12g")
    if sidecar:
        meta = dict(run["properties"])
        meta["channels"] = run["channels"]
        with open(path.with_suffix(".json"), "w", encoding="utf-8") as fh:
            json.dump(meta, fh, indent=1, default=float)
    return path


def write_mat_run(path, scene="imposed_flat", *, run=None, **kwargs):
    """Write a run in washfit's .mat layout: ``time``, one vector per channel (volts), structs
    ``properties`` and ``channels`` (scipy.io.savemat, MATLAB v5).

    Returns
    -------
    pathlib.Path
    """
    import scipy.io

    path = Path(path)
    run = run or make_run(scene, **kwargs)
    doc = {"time": np.asarray(run["time"], dtype=float)}
    doc.update({k: np.asarray(v, dtype=float) for k, v in run["volts"].items()})
    doc["properties"] = dict(run["properties"])
    doc["channels"] = {k: dict(v) for k, v in run["channels"].items()}
    scipy.io.savemat(path, doc, oned_as="column")
    return path


def write_run(path, scene="imposed_flat", **kwargs):
    """Write a run in the format the suffix of `path` names (``.tdms``, ``.csv`` or ``.mat``).

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    if path.suffix == ".tdms":
        return write_tdms_run(path, scene, **kwargs)
    if path.suffix == ".csv":
        return write_csv_run(path, scene, **kwargs)
    if path.suffix == ".mat":
        return write_mat_run(path, scene, **kwargs)
    raise ValueError(f"write_run: unknown suffix {path.suffix!r}")


RIGFILES = SimpleNamespace(
    SCENES=SCENES,
    CONSTANTS=CONSTANTS,
    SIGMA=SIGMA,
    D0=D0,
    CHANNELS=CHANNELS,
    default_properties=default_properties,
    default_channels=default_channels,
    transfer_truth=transfer_truth,
    truth=truth,
    make_run=make_run,
    write_tdms_run=write_tdms_run,
    write_tdms_interleaved=write_tdms_interleaved,
    write_csv_run=write_csv_run,
    write_mat_run=write_mat_run,
    write_run=write_run,
)


@pytest.fixture(scope="session")
def rigfiles():
    """The rig-file writers and their truth, as attributes: ``SCENES``, ``CONSTANTS``, ``SIGMA``,
    ``D0``, ``CHANNELS``, ``default_properties``, ``default_channels``, ``transfer_truth``,
    ``truth``, ``make_run``, ``write_tdms_run``, ``write_tdms_interleaved``, ``write_csv_run``,
    ``write_run`` (see this module's docstring)."""
    return RIGFILES


@pytest.fixture
def rig_file(tmp_path):
    """``rig_file(name="r.tdms", scene="imposed_flat", **kwargs)``: write a raw run to
    ``tmp_path / name`` (folders made) in the format its suffix names (:func:`write_run`: ``.tdms``
    or ``.csv`` with its JSON sidecar), and return its path."""

    def write(name="r.tdms", scene="imposed_flat", **kwargs):
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_run(path, scene, **kwargs)

    return write


@pytest.fixture(params=SCENES)
def rig_scene(request):
    """Each scene the rig files write (:data:`SCENES`), one test each."""
    return request.param


# ------------------------------------------------------------- lock-in records of stage scenes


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


# --------------------------------------------------------------- the paper's sigma(k), as printed
# References for sigma(k), the paper's eq. growth as it is printed (shared by the stability and
# simulator tests; the functions under test live in washfit.model.stability and
# washfit.simulate.truth).


def sigma_decimal(k, m, v, B0, C0, v0, chi, mu, rho, g=G, digits=80):
    """eq. growth as the paper writes it, in `digits`-digit decimal arithmetic of the floats."""
    with localcontext() as ctx:
        ctx.prec = digits
        k, m, v, B0, C0, v0, chi, mu, rho, g = (
            Decimal(float(x)) for x in (k, m, v, B0, C0, v0, chi, mu, rho, g)
        )
        a = mu * g * rho / (m * v * v)
        b = B0 / (m * v)
        c = C0 * g * rho * chi / ((v + v0) ** 2)
        N = (a - c * k * k) ** 2 + (b * k) ** 2
        D = (a * chi - c * k * k) ** 2 + (b * k - k**3) ** 2
        return float(((N / D).ln()) / 2 + chi.ln())


def sigma_naive(k, m, v, B0, C0, v0, chi, mu, rho, g=G):
    """eq. growth as printed, in float64 (loses digits to cancellation at small k)."""
    a = mu * g * rho / (m * v * v)
    b = B0 / (m * v)
    c = C0 * g * rho * chi / (v + v0) ** 2
    N = (a - c * k * k) ** 2 + (b * k) ** 2
    D = (a * chi - c * k * k) ** 2 + (b * k - k**3) ** 2
    return 0.5 * np.log(N / D) + np.log(chi)


@pytest.fixture(scope="session", name="ar1")
def ar1_fixture():
    """``ar1(rng, n, a, sigma_e, shape=())``: AR(1) noise of shape + (n,)."""
    return ar1


@pytest.fixture(scope="session", name="ar1_white_equiv")
def ar1_white_equiv_fixture():
    """``ar1_white_equiv(a, sigma_e, omega, dt)``: the white-noise variance with AR(1) noise's
    density at omega."""
    return ar1_white_equiv


@pytest.fixture(scope="session", name="stage_run")
def stage_run_fixture():
    """``stage_run(scene="imposed_flat", H=..., chi=..., G=..., seed=0, ...)``: a canonical dataset
    of a stage scene with known H (or G) and chi (see :func:`stage_run`)."""
    return stage_run


@pytest.fixture(scope="session", name="sigma_decimal")
def sigma_decimal_fixture():
    """``sigma_decimal(k, m, v, B0, C0, v0, chi, mu, rho, g=G, digits=80)``: eq. growth as the
    paper writes it, in `digits`-digit decimal arithmetic of the floats."""
    return sigma_decimal


@pytest.fixture(scope="session", name="sigma_naive")
def sigma_naive_fixture():
    """``sigma_naive(k, m, v, B0, C0, v0, chi, mu, rho, g=G)``: eq. growth as printed, in float64
    (loses digits to cancellation at small k)."""
    return sigma_naive
