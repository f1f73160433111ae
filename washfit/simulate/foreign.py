"""Write a simulated campaign the way another lab's rig would: its names, millivolts, a logbook.

The same runs as :func:`washfit.simulate.simulate_campaign` (same config, same seed: the same
samples), written with the names of a lab that never heard of washfit: TDMS group ``Untitled``
with channels ``Force 1``, ``Laser A``...; CSV columns ``Force 1 [mV]`` beside ``Time [ms]``;
MATLAB .mat variables ``F1``, ``LA``..., the samples in millivolts, calibrations nowhere in the
files but in the layout file written beside them (``layout.toml``, what the lab would write from
its notebook), and the run conditions in ``logbook.csv`` in the lab's units (velocity in km/h,
sand in grams, excitation frequency in Hz, amplitude in mm). The formats are cycled over the
runs (TDMS, CSV, .mat). ``washfit analyze logbook.csv --layout layout.toml`` on such a folder
gives what ``washfit analyze`` gives on the washfit-layout twin.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from washfit.core.atomic import atomic_path, write_bytes, write_json, write_text

__all__ = ["FOREIGN_FORMATS", "FOREIGN_NAMES", "write_foreign_campaign", "write_foreign_run"]

#: The formats cycled over the runs.
FOREIGN_FORMATS = ("tdms", "csv", "mat")

#: Rig channel -> (TDMS channel of group "Untitled", CSV column, MAT variable).
FOREIGN_NAMES = {
    "force_a": ("Force 1", "Force 1", "F1"),
    "force_b": ("Force 2", "Force 2", "F2"),
    "stage_command": ("Stage", "Stage", "Y"),
    "telemeter_front": ("Laser A", "Laser A", "LA"),
    "telemeter_rear": ("Laser B", "Laser B", "LB"),
    "angle": ("Arm", "Arm", "TH"),
    "lap_index": ("Tour", "Tour", "TOUR"),
}

# The lab's physical units, and SI -> them.
_UNITS = {"N": ("N", 1.0), "m": ("mm", 1e3), "rad": ("deg", 180 / math.pi), "V": ("V", 1.0)}
_GROUP = "Untitled"
_MAT_HEADER = b"MATLAB 5.0 MAT-file, written by washfit.simulate.foreign"


def _mv(volts):
    # The rig's float32 volts as the lab's float64 millivolts.
    return np.asarray(volts, dtype=np.float64) * 1000.0


def write_foreign_run(run, out_dir, fmt):
    """Write one simulated run in the foreign layout.

    Parameters
    ----------
    run : washfit.simulate.SimulatedRun
        The run. [-]
    out_dir : path-like
        Folder. [-]
    fmt : {"tdms", "csv", "mat"}
        Format. [-]

    Returns
    -------
    pathlib.Path
        The file written (``<run_id>.<fmt>``).

    Raises
    ------
    OSError
        When the file cannot be written.
    """
    path = Path(out_dir) / f"{run.spec.run_id}.{fmt}"
    fs = float(run.spec.sample_rate)
    names = [c for c in FOREIGN_NAMES if c in run.volts]
    n = run.volts[names[0]].size
    if fmt == "tdms":
        objects = [RootObject({"Operator": "LabX", "Fs": fs}), GroupObject(_GROUP)]
        for c in names:
            props = {"wf_increment": 1.0 / fs, "wf_start_offset": 0.0, "unit_string": "mV"}
            objects.append(ChannelObject(_GROUP, FOREIGN_NAMES[c][0], _mv(run.volts[c]), props))
        with atomic_path(path) as tmp, TdmsWriter(str(tmp)) as writer:
            writer.write_segment(objects)
    elif fmt == "csv":
        t_ms = np.arange(n) / fs * 1000.0
        cols = np.column_stack([t_ms] + [_mv(run.volts[c]) for c in names]) + 0.0
        buf = io.StringIO()
        buf.write(",".join(["Time [ms]"] + [f"{FOREIGN_NAMES[c][1]} [mV]" for c in names]) + "\n")
        np.savetxt(buf, cols, fmt=["%.12g"] + ["%.17g"] * len(names), delimiter=",")
        write_text(path, buf.getvalue())
    else:
        import scipy.io

        doc = {"t": np.arange(n) / fs, "fs": fs}
        doc.update({FOREIGN_NAMES[c][2]: _mv(run.volts[c]) for c in names})
        buf = io.BytesIO()
        scipy.io.savemat(buf, doc, oned_as="column")
        data = bytearray(buf.getvalue())
        # savemat dates its 116-byte text header: a fixed one keeps the file reproducible.
        data[:116] = _MAT_HEADER.ljust(116)
        write_bytes(path, bytes(data))
    return path


def _layout_text(cfg, channel_properties):
    rig = cfg.rig
    lines = [
        "# LabX's washboard rig, as a layout for washfit (data_schema/layout.schema.json).",
        "# Written by washfit.simulate.foreign; the calibrations are the rig's, per millivolt.",
        "[layout]",
        'name = "LabX rig"',
        "",
        "[logbook]",
        'file = "file"',
        "",
        "[time]",
        'csv = "Time"      # its header says [ms]',
        'mat = "t"',
        'unit = "s"        # where the file names none (the .mat time; the CSV header says ms)',
        "",
    ]
    for c, (tdms, col, var) in FOREIGN_NAMES.items():
        if c not in channel_properties:
            continue
        cal = channel_properties[c]
        unit, k = _UNITS[cal["physical_unit"]]
        lines += [
            f"[channels.{c}]",
            f'tdms = "{_GROUP}/{tdms}"',
            f'csv = "{col}"',
            f'mat = "{var}"',
            'raw_unit = "mV"',
            f'unit = "{unit}"',
            f"slope = {_g(cal['calibration_slope'] * k / 1000.0)}   # [{unit} mV-1]",
            f"offset = {_g(cal['calibration_offset'] * k)}   # [{unit}]",
        ]
        if "error_level" in cal:
            lines.append(f"error_level = {_g(cal['error_level'] * 1000.0)}   # [mV]")
        lines.append("")
    cm = {
        k: _g(getattr(rig, k) * 100)
        for k in ("track_length", "plow_width", "telemeter_front_offset", "telemeter_rear_offset")
    }
    lines += [
        "[rig]",
        f'track_length = {{ value = {cm["track_length"]}, unit = "cm" }}',
        f'plow_width = {{ value = {cm["plow_width"]}, unit = "cm" }}',
        f'plow_angle = {{ value = {_g(rig.plow_angle)}, unit = "deg" }}',
        f'telemeter_front_offset = {{ value = {cm["telemeter_front_offset"]}, unit = "cm" }}',
        f'telemeter_rear_offset = {{ value = {cm["telemeter_rear_offset"]}, unit = "cm" }}',
        f'arm_length = {{ value = {_g(rig.arm_length * 100)}, unit = "cm" }}',
        "",
        "[properties]",
        'run_id = { file_name = "^(.+)$" }',
        f'campaign = {{ constant = "{cfg.name}" }}',
        'scene = { logbook = "experiment" }',
        'velocity = { logbook = "velocity" }',
        'plowed_mass = { logbook = "sand" }',
        'plow_mass = { logbook = "plow" }',
        'n_laps = { logbook = "laps" }',
        'excitation_frequency = { logbook = "frequency" }',
        'excitation_amplitude = { logbook = "amplitude" }',
        "",
    ]
    return "\n".join(lines)


_LOGBOOK = (
    "file",
    "experiment",
    "velocity [km h-1]",
    "sand [g]",
    "plow [g]",
    "laps",
    "frequency [Hz]",
    "amplitude [mm]",
)


def _g(x):
    # 15 significant digits: what a lab's spreadsheet shows, without the binary tail (14.4999..).
    return f"{x:.15g}"


def _scaled(x, factor):
    """`x` (a float) times a decimal `factor`, exactly, as decimal text: 0.6 m/s -> "2.16"."""
    from decimal import Decimal

    return format((Decimal(repr(float(x))) * Decimal(factor)).normalize(), "f")


def _frequency(k, v):
    """The frequency f [Hz] (as text) for which washfit's 2 pi f / v is `k` to the last bit.

    A lab writes the frequency it imposed; a twin campaign must give the very wavenumber the
    washfit layout holds, or the two analyses differ by the rounding of k.
    """
    f0 = k * v / (2 * math.pi)
    for step in range(64):
        for sign in (1, -1):
            f = f0
            for _ in range(step):
                f = float(np.nextafter(f, sign * math.inf))
            if 2 * math.pi * float(repr(f)) / v == k:
                return repr(f)
    return repr(f0)


def _logbook_row(name, props):
    def num(key, factor):
        v = props.get(key)
        return "" if v is None else _scaled(v, factor)

    freq = ""
    if "excitation_wavenumber" in props:
        freq = _frequency(props["excitation_wavenumber"], props["velocity"])
    cells = [
        name,
        props["scene"],
        num("velocity", "3.6"),
        num("plowed_mass", "1000"),
        num("plow_mass", "1000"),
        str(props["n_laps"]) if "n_laps" in props else "",
        freq,
        num("excitation_amplitude", "1000"),
    ]
    return ",".join(cells)


def write_foreign_campaign(config, out_dir, seed=None, formats=FOREIGN_FORMATS):
    """Simulate a campaign and write it in the foreign layout, with its layout and logbook.

    Parameters
    ----------
    config : str, path-like, dict or CampaignConfig
        The campaign config (as for :func:`washfit.simulate.simulate_campaign`). [-]
    out_dir : path-like
        Destination folder (created). [-]
    seed : int, optional
        Campaign seed; default the config's. [-]
    formats : sequence of str
        Formats cycled over the runs (``"tdms"``, ``"csv"``, ``"mat"``). [-]

    Returns
    -------
    dict
        The content of ``truth.json`` (campaign, seed, constants, each run's file). [-]

    Raises
    ------
    ConfigError
        When the config is invalid.
    OSError
        When a file cannot be written.
    """
    from washfit.simulate import SIMULATOR, simulate_run
    from washfit.simulate.config import load_config

    cfg = load_config(config)
    seed = cfg.seed if seed is None else int(seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows, runs, channel_props = [], {}, {}
    for i, spec in enumerate(cfg.runs):
        run = simulate_run(spec, cfg, seed)
        path = write_foreign_run(run, out, formats[i % len(formats)])
        rows.append(_logbook_row(path.name, run.properties))
        runs[spec.run_id] = {"file": path.name, "scene": spec.scene}
        for c, p in run.channel_properties.items():
            channel_props.setdefault(c, p)
    write_text(out / "layout.toml", _layout_text(cfg, channel_props))
    write_text(out / "logbook.csv", "\n".join([",".join(_LOGBOOK)] + rows) + "\n")
    truth = {
        "campaign": cfg.name,
        "seed": seed,
        "generator": SIMULATOR,
        "layout": "foreign (washfit.simulate.foreign)",
        "constants": cfg.constants.as_dict(),
        "runs": runs,
    }
    write_json(out / "truth.json", truth)
    return truth
