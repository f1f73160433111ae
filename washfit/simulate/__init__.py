"""Synthetic rig: a forward simulator of the four scenes with known truth.

Writes runs in the rig's own format (``data_schema/ACQUISITION.md``: TDMS or CSV + JSON) from a
truth (mu, chi, rho, B0, C0, v0) and rig and sensor parameters, plus a ``truth.json`` holding
the constants and, per run, the exact H, G, chi or sigma. With ``[sand_variation]`` each run
draws its own constants around the truth (the population), recorded per run in truth.json.

The model is linear, as the paper's is: small heights, the lift laws of eq_lift_1/eq_lift_2, the
mass balance eq_Mdot and the imprint eq_chi; the free plow's arm is taken as horizontal in the
dynamics (its angle sensor then records arcsin(y / arm_length)).

Scenes: ``imposed_flat`` and ``rippled_horizontal`` (stage, see :mod:`.scenes`), ``free_growth``
and ``free_flat`` (the free plow over many laps, see :mod:`.freeplow`). Effects (each off-able,
see :class:`.config.SensorConfig`): coloured granular force noise, white electronic noise, the
track's lap-periodic force, sand loss, 16-bit quantisation, telemeter dropouts, bed roughness.

Deterministic: the same config and seed give byte-identical files (each run draws from its own
``numpy.random.SeedSequence(seed, spawn_key=(1, crc32(run_id)))``; no clock time in any file).

Command line::

    washfit simulate synthetic_data/example_campaign.toml --out synthetic_data/example_campaign

Python::

    from washfit.simulate import simulate_campaign
    truth = simulate_campaign("synthetic_data/example_campaign.toml", "out/")
"""

from __future__ import annotations

import logging
import zlib
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from washfit.core.atomic import write_json
from washfit.core.errors import ConfigError
from washfit.records import schema
from washfit.simulate import channels, scenes, sensors, writers
from washfit.simulate.config import CampaignConfig, RunSpec, SensorConfig, load_config

__all__ = [
    "CampaignConfig",
    "RunSpec",
    "SensorConfig",
    "SimulatedRun",
    "load_config",
    "run_properties",
    "simulate_campaign",
    "simulate_run",
    "write_simulated_run",
]

log = logging.getLogger(__name__)

SIMULATOR = "washfit.simulate"


class SimulatedRun:
    """One simulated run: properties, channel voltages and truth.

    Attributes
    ----------
    spec : RunSpec
    properties : dict
        Run properties (root properties of the TDMS file).
    volts : dict
        {channel: float32 ndarray}. [V]
    channel_properties : dict
    truth : dict
    physical : scenes.PhysicalRecord
        The noiseless-of-electronics physical signals (before calibration and quantisation).
    """

    def __init__(self, spec, properties, volts, channel_properties, truth, physical):
        self.spec = spec
        self.properties = properties
        self.volts = volts
        self.channel_properties = channel_properties
        self.truth = truth
        self.physical = physical


def _rng(seed, *key):
    return np.random.default_rng(
        np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key))
    )


def _track(cfg, seed):
    k, a, p = sensors.lap_disturbance_profile(
        _rng(seed, 0), cfg.sensors.lap_disturbance, cfg.sensors.lap_harmonics, cfg.rig.track_length
    )
    return scenes.Track(cfg.rig.track_length, k, a, p)


def run_properties(spec, cfg, seed):
    """The run properties of `spec` as the rig writes them (data_schema/ACQUISITION.md), and extras.

    Parameters
    ----------
    spec : RunSpec
        The run.
    cfg : CampaignConfig
        The campaign.
    seed : int
        Campaign seed (an extra property).

    Returns
    -------
    dict
    """
    rig = cfg.rig
    p = {
        "run_id": spec.run_id,
        "campaign": cfg.name,
        "scene": spec.scene,
        "velocity": float(spec.velocity),
        "track_length": float(rig.track_length),
        "plow_width": float(rig.plow_width),
        "plow_angle": float(rig.plow_angle),
        "telemeter_front_offset": float(rig.telemeter_front_offset),
        "telemeter_rear_offset": float(rig.telemeter_rear_offset),
        "sample_rate": float(spec.sample_rate),
    }
    sc = schema.scene(spec.scene)
    if sc.rig == "arm":
        p["plow_mass"] = float(spec.plow_mass)
        p["arm_length"] = float(rig.arm_length)
        p["n_laps"] = int(spec.n_laps)
    else:
        p["plowed_mass"] = float(spec.plowed_mass)
    if sc.excited:
        p["excitation_amplitude"] = float(spec.amplitude)
        p["excitation_wavenumber"] = float(spec.wavenumber)
    p["simulator"] = SIMULATOR
    p["simulator_seed"] = int(seed)
    return p


def simulate_run(spec, config, seed=None):
    """Simulate one run in memory.

    Parameters
    ----------
    spec : RunSpec or str
        The run, or its run_id in `config`.
    config : CampaignConfig, dict or path
        The campaign (constants, rig, sensors).
    seed : int, optional
        Campaign seed; default the config's.

    Returns
    -------
    SimulatedRun

    Raises
    ------
    ConfigError
        When the config is invalid or `spec` names no run of it, or when a stage run's signals
        leave what the rig records (a channel at the ADC's rails). A free run whose growing ripple
        would take a channel to the rails (or the tip beyond the arm) is instead stopped after the
        last whole lap before it: its ``n_laps`` is the laps recorded, ``n_laps_requested`` and
        ``simulator_stopped`` (run properties and truth) say what was asked and why; fewer than 2
        such laps is a ConfigError.
    """
    cfg = load_config(config)
    seed = cfg.seed if seed is None else int(seed)
    spec = _find_spec(spec, cfg)
    rng = _rng(seed, 1, zlib.crc32(spec.run_id.encode()))
    # the run's own sand (the population truth itself when [sand_variation] is off)
    const = cfg.sand.draw(cfg.constants, _rng(seed, 2, zlib.crc32(spec.run_id.encode())))
    rec = _physical_record(spec, cfg, seed, rng, const)
    free = schema.scene(spec.scene).rig == "arm"
    try:
        volts, props, dropped = channels.render_channels(
            rec,
            spec.scene,
            cfg.rig,
            cfg.sensors,
            rng,
            run_id=spec.run_id,
            velocity=spec.velocity if free else None,
        )
    except channels.OutOfRangeError as exc:
        if not free:
            raise ConfigError(
                f"{cfg.source}: {exc}; lower plowed_mass, amplitude or the noise, or "
                f"change [rig] calibrations"
            ) from None
        return _stopped_run(spec, cfg, seed, exc)
    truth = _run_truth(spec, rec, free)
    truth["dropped_samples"] = dropped
    truth["lap_passages"] = rec.pulse_times.tolist()
    if cfg.sand.enabled:
        truth["sand"] = const.as_dict()  # this run's draw (its H, G, chi, ... above use it)
    return SimulatedRun(spec, run_properties(spec, cfg, seed), volts, props, truth, rec)


def _find_spec(spec, cfg):
    if not isinstance(spec, str):
        return spec
    found = [r for r in cfg.runs if r.run_id == spec]
    if not found:
        raise ConfigError(f"{cfg.source}: no run with run_id {spec!r}")
    return found[0]


def _physical_record(spec, cfg, seed, rng, const):
    """The run's physics, by the scene's generator in :mod:`.scenes` (scenes.json ``simulate``)."""
    track = _track(cfg, seed)
    sens, rig = cfg.sensors, cfg.rig
    # both profiles are drawn for every scene, so that the draws after them keep their order
    rough = [
        sensors.rough_profile(rng, sens.bed_roughness, sens.roughness_length, rig.track_length)
        for _ in range(2)
    ]
    generator = getattr(scenes, schema.scene(spec.scene).simulate["generator"])
    if generator is scenes.free_plow:
        return generator(spec, rig, sens, const, rng, track, rough[0])
    return generator(spec, rig, sens, const, rng, track, *rough)


def _stopped_run(spec, cfg, seed, exc):
    """A growing free run stopped after the last whole lap the rig records in range."""
    rig = cfg.rig
    keep = int(exc.time * spec.velocity // rig.track_length)
    if keep < 2:
        raise ConfigError(
            f"{cfg.source}: {exc}; fewer than 2 whole laps before it: lower the "
            f"amplitude, bed_roughness or the noise"
        ) from None
    short = replace(spec, n_laps=keep, duration=keep * rig.track_length / spec.velocity)
    run = simulate_run(short, cfg, seed)
    # (a shorter run has other noise draws: it may stop earlier still, for its own reason)
    reason = run.truth.get("stopped_reason", str(exc))
    note = f"stopped after lap {run.spec.n_laps} of {spec.n_laps}: {reason}"
    log.warning("%s", note)
    run.properties["n_laps_requested"] = int(spec.n_laps)
    run.properties["simulator_stopped"] = note
    run.truth.update(n_laps_requested=int(spec.n_laps), stopped_reason=reason, stopped=note)
    return run


def _run_truth(spec, rec, free):
    truth = {
        "scene": spec.scene,
        "velocity": spec.velocity,
        "duration": float(rec.time.size / spec.sample_rate),
        "sample_rate": spec.sample_rate,
        "n_samples": int(rec.time.size),
    }
    if free:
        truth["plow_mass"] = spec.plow_mass
    truth["plowed_mass"] = spec.plowed_mass
    if np.isfinite(spec.wavenumber):
        truth["wavenumber"] = spec.wavenumber
        truth["omega"] = spec.velocity * spec.wavenumber
        if not free:
            truth["n_periods"] = truth["omega"] * truth["duration"] / (2 * np.pi)
    truth.update(rec.truth)
    return truth


def write_simulated_run(run, out_dir):
    """Write a :class:`SimulatedRun` into `out_dir` in its spec's format.

    Parameters
    ----------
    run : SimulatedRun
    out_dir : str or path-like
        Folder.

    Returns
    -------
    list of pathlib.Path
        The files written (``RUN.tdms``, or ``RUN.csv`` and ``RUN.json``).

    Raises
    ------
    OSError
        When a file cannot be written.
    """
    out = Path(out_dir)
    if run.spec.format == "csv":
        path = out / f"{run.spec.run_id}.csv"
        writers.write_csv(
            path, run.properties, run.volts, run.channel_properties, run.spec.sample_rate
        )
        return [path, path.with_suffix(".json")]
    path = out / f"{run.spec.run_id}.tdms"
    writers.write_tdms(
        path, run.properties, run.volts, run.channel_properties, run.spec.sample_rate
    )
    return [path]


def simulate_campaign(config, out_dir, seed=None, only=None, progress=None):
    """Simulate every run of a campaign and write the runs and ``truth.json`` into `out_dir`.

    Parameters
    ----------
    config : str, path-like, dict or CampaignConfig
        The campaign config (TOML file or its content).
    out_dir : str or path-like
        Destination folder (created).
    seed : int, optional
        Campaign seed; default ``[campaign] seed`` of the config.
    only : iterable of str, optional
        Simulate only these run_ids; the truth of the folder's other runs (same campaign and seed)
        is kept in truth.json.
    progress : callable, optional
        Called as progress(i, n, run_id) after each run.

    Returns
    -------
    dict
        The content of ``truth.json``.

    Raises
    ------
    ConfigError
        When the config is invalid.
    OSError
        When a file cannot be written.
    """
    cfg = load_config(config)
    seed = cfg.seed if seed is None else int(seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    specs = [r for r in cfg.runs if only is None or r.run_id in set(only)]
    if only is not None:
        missing = sorted(set(only) - {r.run_id for r in specs})
        if missing:
            raise ConfigError(f"{cfg.source}: no run(s) with run_id {missing}")
    runs_truth = {}
    for i, spec in enumerate(specs):
        run = simulate_run(spec, cfg, seed)
        files = write_simulated_run(run, out)
        run.truth["files"] = [f.name for f in files]
        runs_truth[spec.run_id] = run.truth
        log.debug("simulated %s (%s, %d samples)", spec.run_id, spec.scene, run.truth["n_samples"])
        if progress:
            progress(i + 1, len(specs), spec.run_id)
    previous = {}
    if only is not None and (out / "truth.json").exists():
        # a partial rerun into a campaign folder keeps the other runs' truth
        import json

        try:
            old = json.loads((out / "truth.json").read_text())
            if old.get("campaign") == cfg.name and old.get("seed") == seed:
                previous = old.get("runs", {})
        except (OSError, ValueError):
            previous = {}
    runs_truth = {**previous, **runs_truth}
    truth = {
        "campaign": cfg.name,
        "seed": seed,
        "generator": SIMULATOR,
        "config": Path(cfg.source).name if cfg.source != "<dict>" else None,
        "constants": cfg.constants.as_dict(),
        "constant_units": {
            "mu": "1",
            "chi": "1",
            "B0": "kg m-1 s-1",
            "C0": "m2 kg-1",
            "v0": "m s-1",
            "rho": "kg m-2",
            "g": "m s-2",
            "P": "N m-2",
        },
        "rig": {k: v for k, v in asdict(cfg.rig).items()},
        "sensors": asdict(cfg.sensors),
        "runs": runs_truth,
    }
    if cfg.scans:
        from washfit.simulate.scans import write_scan_campaign

        # Own seeds (spawn key 13): adding scans never changes the runs.
        truth["scans"] = write_scan_campaign(
            out, cfg.scans, seed=seed, subfolder="scans", truth=None
        )
    if cfg.sand.enabled:
        # only when on, so that a campaign without it keeps its truth.json byte for byte
        truth["sand_variation"] = {
            "standard_deviation": asdict(cfg.sand),
            "population": cfg.constants.as_dict(),
            "note": "each run's constants are drawn around the population values (runs.*.sand); "
            "a campaign's constants estimate the population means, the spread their "
            "run-to-run standard deviation",
        }
    write_json(out / "truth.json", truth)
    return truth
