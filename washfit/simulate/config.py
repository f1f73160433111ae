"""Simulator campaign configuration: a TOML file (or a dict) -> validated dataclasses.

A campaign config has the sections ``[campaign]`` (name, seed), ``[truth]`` (the constants),
``[rig]`` (geometry, calibrations), ``[sensors]`` (each effect's parameter; 0 switches it off),
``[defaults]`` (sample rate, format, record lengths), ``[sand_variation]`` (the sand's run-to-run
standard deviations, :class:`SandVariation`; absent or 0 = every run sees the truth) and any number
of ``[[group]]`` (a family of runs sharing scene, velocity and mass, expanded into one run per
frequency or track mode) and ``[[run]]`` (one run, every field explicit). See
``synthetic_data/example_campaign.toml``. Errors name the file and the field (``ConfigError``).

``[[group]]`` fields: ``scene``; ``velocity`` [m s-1]; ``plowed_mass`` [kg] (stage scenes) or
``plow_mass`` [kg] (free scenes, <M> = m / mu); the frequencies as one of ``omega_over_omega_c``
(multiples of (v + v0) / sqrt(C0 <M>)), ``wavenumbers`` [m-1] or ``modes`` (track modes j,
k = 2 pi j / L); ``snap`` ("laps", the imposed_flat default: records of whole laps and whole
periods with k at least two frequency resolutions off every lap harmonic; "mode", the default of
the scenes whose bed must close on the track; "half_mode"; "none"); ``amplitude`` [m];
``format`` ("tdms" or "csv", or a list cycled over the group's runs); ``sample_rate`` [Hz];
``n_periods``, ``duration`` [s] (stage scenes); ``n_laps``, ``internal_rate`` [Hz], ``method``,
``saturation_amplitude`` [m] (free scenes; 0 = the linear model), ``drift`` (free scenes; true,
the default, is the model; false takes each mode's phase advance per lap out of the bed, a test
switch for the drift analysis), ``coarsening`` (free scenes with a saturation amplitude; the share
of a track mode's power handed to the next longer mode per lap once the bed is half saturated,
in [0, 0.5); 0, the default, is none); ``prefix`` of the run_ids;
``count`` (free_flat runs). ``[defaults]`` holds ``sample_rate``, ``format``, ``min_periods``,
``min_duration``, ``max_duration``, ``amplitude``, ``ripple_amplitude``, ``n_laps``,
``internal_rate``, ``method``, ``saturation_amplitude``. ``[[run]]`` takes the fields of
:class:`RunSpec` directly. ``[[scans]]`` (optional; none by default) adds a series of lab profile
scans with known wavelength and growth (the fields of
:class:`washfit.simulate.scans.ScanSeriesSpec`), written under ``scans/`` with a
``scans_manifest.csv``.

Free runs: the integration step must keep the per-lap growth error of the analysed modes (the
shaped mode of a free_growth run; the track modes of 10-125 m-1 of a free_flat run) within
``freeplow.STEP_TOLERANCE`` = 1e-3 (foh's error is (omega dt)^2 / 12, so omega dt <= 0.11 rad).
An ``internal_rate`` given in the config that misses it is a ConfigError naming the rate needed;
when none is given the step rate is 2 kHz, raised (to a multiple of 100 Hz) as far as needed.
A free_growth mode above 0.4 of the DAQ rate is a ConfigError naming ``sample_rate``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from washfit.core import qc
from washfit.core.errors import ConfigError
from washfit.records import schema
from washfit.simulate.freeplow import STEP_TOLERANCE, lap_gain_error, samples_per_lap
from washfit.simulate.truth import Constants, omega_c, track_modes, transfer_G, transfer_H

__all__ = [
    "SCENES",
    "CampaignConfig",
    "RigConfig",
    "RunSpec",
    "SandVariation",
    "SensorConfig",
    "load_config",
]

#: The scenes of the shipped registry (data_schema/scenes.json); the config checks against the one
#: in use (washfit.records.schema.scene_names()).
SCENES = schema.SCENES
FORMATS = ("tdms", "csv")


@dataclass(frozen=True)
class SensorConfig:
    """Sensor and rig effects; each is switched off by setting it to 0.

    Attributes
    ----------
    granular_relative_scatter : float
        Coloured granular force noise on the stage scenes, scaled per run so that the standard
        error (per component) of H (or G) from the whole record is this fraction of |H|
        (the paper: |H| scatters by about 15 %, arg H by 5 % of pi = 0.16 rad, the same circular
        scatter). [1]
    granular_corner_frequency : float
        Corner of the granular noise's first-order low-pass spectrum. [Hz]
    free_force_rms : float
        Rms of the granular force fluctuation driving a free plow. [N]
    electronic_noise : float
        White noise added to every channel's voltage. [V]
    lap_disturbance : float
        Rms of the lap-periodic force from the track's unevenness (a property of the track:
        the same for every run of a campaign, phase-locked to x). [N]
    lap_harmonics : int
        Number of lap harmonics of that disturbance (amplitudes falling as 1/j). [1]
    sand_loss_rate : float
        Sand lost at the blade's edges (a slow drift of M). [kg s-1]
    quantization_bits : int
        ADC resolution over +-10 V; 0 leaves the voltages unquantised. [1]
    dropout_rate : float
        Telemeter dropouts (samples at the error level) per second, each telemeter. [s-1]
    dropout_duration : float
        Mean dropout length. [s]
    bed_roughness : float
        Rms roughness of the bed. [m]
    roughness_length : float
        Correlation length of the roughness. [m]
    """

    granular_relative_scatter: float = 0.15
    granular_corner_frequency: float = 1.0
    free_force_rms: float = 0.002
    electronic_noise: float = 5e-4
    lap_disturbance: float = 0.03
    lap_harmonics: int = 3
    sand_loss_rate: float = 1e-4
    quantization_bits: int = 16
    dropout_rate: float = 0.02
    dropout_duration: float = 0.05
    bed_roughness: float = 5e-5
    roughness_length: float = 0.005

    def off(self):
        """The same config with every effect switched off (a noiseless, exact record)."""
        return replace(
            self,
            granular_relative_scatter=0.0,
            free_force_rms=0.0,
            electronic_noise=0.0,
            lap_disturbance=0.0,
            sand_loss_rate=0.0,
            quantization_bits=0,
            dropout_rate=0.0,
            bed_roughness=0.0,
        )


@dataclass(frozen=True)
class SandVariation:
    """The sand's run-to-run variation: each run draws its own constants around the truth.

    Packing, moisture and the plowed mound change from run to run (the paper's χ = 0.9 ± 0.05 and
    "typical uncertainty of 10 %" on b and c are such spreads). Each field is the standard
    deviation of one run's draw (normal, independent across constants and runs, centred on the
    ``[truth]`` value, which is then the population mean); 0 switches it off and is the default.
    A run's draw comes from its own random stream (``SeedSequence(seed, spawn_key=(2,
    crc32(run_id)))``), so switching it on changes no other draw of the run.

    Attributes
    ----------
    B0_relative : float
        Standard deviation of B0 per run, as a fraction of B0. [1]
    C0_relative : float
        Standard deviation of C0 per run, as a fraction of C0. [1]
    rho_relative : float
        Standard deviation of ρ per run, as a fraction of ρ. [1]
    chi : float
        Standard deviation of χ per run. [1]
    mu : float
        Standard deviation of μ per run. [1]
    """

    B0_relative: float = 0.0
    C0_relative: float = 0.0
    rho_relative: float = 0.0
    chi: float = 0.0
    mu: float = 0.0

    @property
    def enabled(self):
        """True when any standard deviation is positive."""
        return any(getattr(self, f.name) > 0 for f in fields(self))

    def relative_sd(self, const):
        """Each varied constant's relative standard deviation per run: {name: sd / value}. [1]"""
        return {
            "B0": self.B0_relative,
            "C0": self.C0_relative,
            "rho": self.rho_relative,
            "chi": self.chi / const.chi,
            "mu": self.mu / const.mu,
        }

    def draw(self, const, rng):
        """One run's constants: each varied one times (1 + relative sd × a standard normal).

        Parameters
        ----------
        const : Constants
            The population values (the config's ``[truth]``).
        rng : numpy.random.Generator
            The run's own sand stream.

        Returns
        -------
        Constants
            `const` itself when the variation is off (no number is drawn).
        """
        if not self.enabled:
            return const
        z = rng.standard_normal(5)  # always five draws, in this order, whichever are on
        rel = self.relative_sd(const)
        new = {k: float(getattr(const, k) * (1.0 + rel[k] * zk)) for k, zk in zip(SAND_ORDER, z)}
        return replace(const, **new)


#: Order of the five standard normals of a run's sand draw.
SAND_ORDER = ("B0", "C0", "rho", "chi", "mu")
#: A draw must stay physical (positive, χ <= 1) out to this many standard deviations. [1]
SAND_MARGIN = 5.0


@dataclass(frozen=True)
class RigConfig:
    """Rig geometry and calibrations (physical = slope * volts + offset).

    Attributes
    ----------
    track_length : float
        L. [m]
    plow_width : float
        Blade width. [m]
    plow_angle : float
        Blade inclination. [deg]
    telemeter_front_offset : float
        Front spot ahead of the tip. [m]
    telemeter_rear_offset : float
        Rear spot behind the tip. [m]
    arm_length : float
        Pivot-to-tip length of the free plow's arm. [m]
    start_position : float
        Track position of the tip at t = 0. [m]
    standoff_front, standoff_rear : float
        Telemeter distance to the mean bed. [m]
    load_share : float
        Fraction of the lift carried by force_a. [1]
    calibrations : dict
        {channel: {"slope", "offset", "physical_unit"[, "error_level"]}}.
    """

    track_length: float = 5.0
    plow_width: float = 0.145
    plow_angle: float = 45.0
    telemeter_front_offset: float = 0.05
    telemeter_rear_offset: float = 0.08
    arm_length: float = 0.5
    start_position: float = 1.0
    standoff_front: float = 0.121
    standoff_rear: float = 0.118
    load_share: float = 0.52
    calibrations: dict = field(
        default_factory=lambda: {
            "force_a": {"slope": 0.9985, "offset": -0.012, "physical_unit": "N"},
            "force_b": {"slope": 1.0021, "offset": 0.008, "physical_unit": "N"},
            "stage_command": {"slope": 0.001, "offset": 0.0, "physical_unit": "m"},
            "telemeter_front": {
                "slope": 0.004,
                "offset": 0.12,
                "physical_unit": "m",
                "error_level": 10.0,
            },
            "telemeter_rear": {
                "slope": 0.004,
                "offset": 0.12,
                "physical_unit": "m",
                "error_level": 10.0,
            },
            "angle": {"slope": 0.01, "offset": 0.0, "physical_unit": "rad"},
            "lap_index": {"slope": 1.0, "offset": 0.0, "physical_unit": "V"},
        }
    )


@dataclass(frozen=True)
class RunSpec:
    """One run to simulate (all fields resolved).

    Attributes
    ----------
    run_id : str
        Unique within the campaign.
    scene : str
        One of SCENES.
    velocity : float
        v. [m s-1]
    duration : float
        Record length. [s]
    sample_rate : float
        DAQ rate. [Hz]
    format : str
        "tdms" or "csv".
    plowed_mass : float
        <M> (stage scenes; m / mu for free ones). [kg]
    plow_mass : float
        m (free scenes; NaN otherwise). [kg]
    amplitude : float
        A_y or A_h (0 for free_flat). [m]
    wavenumber : float
        k (NaN for free_flat). [m-1]
    phase : float
        Phase of the excitation (NaN: drawn from the seed). [rad]
    n_laps : int
        Laps of a free run. [1]
    internal_rate : float
        Integration step rate of a free run (at least the DAQ rate; checked or chosen by the
        config, see the module docstring). [Hz]
    method : str
        Discretisation of the free plow ("foh", "zoh").
    saturation_amplitude : float
        Free scenes: the imprint saturates at A_s, chi y / (1 + |chi y / A_s|^4)^(1/4) (see
        ``washfit.simulate.freeplow.imprint``); 0, the default, is the paper's linear model. [m]
    drift : bool
        Free scenes: False takes each track mode's phase advance per lap out of the bed after every
        lap (``washfit.simulate.freeplow.integrate_free_plow``), so that the pattern does not move;
        True, the default, is the model.
    coarsening : float
        Free scenes with a saturating imprint: the share kappa of each track mode's power handed
        to the next longer mode at every passage once the bed has reached half the saturation
        amplitude (``washfit.simulate.freeplow.coarsen``), a coarsening bed; 0, the default, is
        none. [1]
    """

    run_id: str
    scene: str
    velocity: float
    duration: float
    sample_rate: float
    format: str = "tdms"
    plowed_mass: float = float("nan")
    plow_mass: float = float("nan")
    amplitude: float = 0.0
    wavenumber: float = float("nan")
    phase: float = float("nan")
    n_laps: int = 0
    internal_rate: float = 2000.0
    method: str = "foh"
    saturation_amplitude: float = 0.0
    drift: bool = True
    coarsening: float = 0.0


@dataclass(frozen=True)
class CampaignConfig:
    """A whole simulated campaign.

    Attributes
    ----------
    name : str
        Campaign name (run property ``campaign``).
    seed : int
        Default seed.
    constants : Constants
        The truth.
    rig : RigConfig
    sensors : SensorConfig
    runs : tuple of RunSpec
    source : str
        Where the config came from.
    scans : tuple of washfit.simulate.scans.ScanSeriesSpec
        Lab profile scan series (``[[scans]]``).
    sand : SandVariation
        The sand's run-to-run variation (off by default).
    """

    name: str
    seed: int
    constants: Constants
    rig: RigConfig
    sensors: SensorConfig
    runs: tuple
    source: str = "<dict>"
    scans: tuple = ()
    sand: SandVariation = SandVariation()


_DEFAULTS = {
    "sample_rate": 100.0,
    "format": "tdms",
    "min_periods": 8,
    "min_duration": 30.0,
    "amplitude": 0.002,
    "ripple_amplitude": 0.001,
    "n_laps": 25,
    "internal_rate": None,
    "method": "foh",
    "max_duration": 300.0,
    "saturation_amplitude": 0.0,
}

#: Free-plow step rate when the config gives none (raised as far as the step check needs). [Hz]
AUTO_INTERNAL_RATE = 2000.0
METHODS = ("foh", "zoh", "bilinear", "euler", "backward_diff", "impulse")


def _free_step(where, scene, m, v, k, fs, internal_rate, method, const, L):
    """The free run's step rate: checked (given) or chosen (None) against STEP_TOLERANCE. [Hz]"""
    if method not in METHODS:
        raise ConfigError(f"{where}: method must be one of {METHODS}, got {method!r}")
    if schema.scene(scene).excited:
        ks = np.array([k])
        if v * k / (2 * math.pi) > 0.4 * fs:
            raise ConfigError(
                f"{where}: the shaped mode k = {k:.1f} m-1 at v = {v} m/s is "
                f"{v * k / 2 / math.pi:.1f} Hz, too close to Nyquist at sample_rate "
                f"{fs} Hz (keep it below 0.4 of the rate)"
            )
    else:
        ks = track_modes(L, 10.0, 125.0)  # where free_flat runs are analysed (the paper's domain)
    given = internal_rate is not None
    if given:
        internal_rate = _num({"internal_rate": internal_rate}, "internal_rate", where)
    rate = float(internal_rate) if given else AUTO_INTERNAL_RATE
    for _ in range(8):  # the error is second order in dt: one or two refinements suffice
        dt = L / v / samples_per_lap(L, v, max(rate, fs))
        err = np.abs(lap_gain_error(m, v, ks, dt, const, method))
        if err.max() <= STEP_TOLERANCE:
            return rate
        needed = 100.0 * math.ceil(
            max(rate, fs) * math.sqrt(err.max() / STEP_TOLERANCE) * 1.05 / 100.0
        )
        if given:
            kw = ks[int(np.argmax(err))]
            raise ConfigError(
                f"{where}: internal_rate {internal_rate:g} Hz is too coarse for this {scene} run: "
                f"omega dt = {v * kw * dt:.2f} rad at k = {kw:.1f} m-1 makes the growth per lap "
                f"wrong by {err.max():.1e} (> {STEP_TOLERANCE:g}); use internal_rate >= "
                f"{needed:.0f} Hz"
            )
        rate = needed
    raise ConfigError(
        f"{where}: no integration step rate up to {rate:g} Hz keeps the growth per lap "
        f"within {STEP_TOLERANCE:g}; set internal_rate"
    )


def _section(cfg, name, cls, src):
    data = dict(cfg.get(name, {}))
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{src}: [{name}] has unknown field(s) {unknown}; known: {sorted(known)}")
    for f in fields(cls):
        if f.name in data and f.name != "calibrations":
            if not isinstance(data[f.name], (int, float)) or isinstance(data[f.name], bool):
                raise ConfigError(
                    f"{src}: [{name}] {f.name} must be a number, got {data[f.name]!r}"
                )
            if data[f.name] < 0 and not f.name.startswith("start"):
                raise ConfigError(f"{src}: [{name}] {f.name} must be >= 0, got {data[f.name]!r}")
    if "calibrations" in data:
        merged = dict(cls().calibrations)
        for ch, cal in data["calibrations"].items():
            merged[ch] = {**merged.get(ch, {}), **cal}
        data["calibrations"] = merged
    return cls(**data)


def _coarsening(d, where, saturation):
    """The ``coarsening`` field of a free run or group: a share in [0, 0.5), with a saturation."""
    kappa = d.get("coarsening", 0.0)
    if isinstance(kappa, bool) or not isinstance(kappa, int | float) or not 0 <= kappa < 0.5:
        raise ConfigError(
            f"{where}: field 'coarsening' must be a number in [0, 0.5), got {kappa!r}"
        )
    if kappa > 0 and not saturation > 0:
        raise ConfigError(
            f"{where}: field 'coarsening' needs a saturating bed (saturation_amplitude > 0): the "
            "coarsening starts when the bed reaches half the saturation amplitude"
        )
    return float(kappa)


def _num(d, key, where, default=None, positive=True):
    val = d.get(key, default)
    if val is None:
        raise ConfigError(f"{where}: field {key!r} is required")
    if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val):
        raise ConfigError(f"{where}: field {key!r} must be a finite number, got {val!r}")
    if positive and val <= 0:
        raise ConfigError(f"{where}: field {key!r} must be > 0, got {val!r}")
    return float(val)


def _duration(omega, d, defaults):
    n = max(defaults["min_periods"], math.ceil(defaults["min_duration"] * omega / (2 * math.pi)))
    n = int(d.get("n_periods", n))
    return n * 2 * math.pi / omega


def _snap(k, how, L, where):
    step = 2 * math.pi / L
    if how == "none":
        return k
    if how == "mode":
        return max(1, round(k / step)) * step
    if how == "half_mode":
        # halfway between two lap harmonics: farthest from the track's unevenness
        return (max(0, math.floor(k / step)) + 0.5) * step
    raise ConfigError(f"{where}: snap must be 'none', 'laps', 'mode' or 'half_mode', got {how!r}")


def _whole_laps(k, v, L, defaults):
    """Record of whole laps holding whole periods, k off every lap harmonic by >= 2 resolutions.

    With a record of N laps, the DFT resolution in k is 2 pi / (N L) and k = n 2 pi / (N L) for n
    whole periods; the lap harmonics sit at multiples of N. Choosing n mod N in [2, N - 2] makes
    the excitation exactly orthogonal to the track's unevenness over the record and at least two
    resolutions from it.

    Returns
    -------
    k : float
        Snapped wavenumber. [m-1]
    duration : float
        Record length. [s]
    """
    T = L / v
    step = 2 * math.pi / L
    omega = v * k
    n_lap = max(
        4,
        math.ceil(defaults["min_duration"] / T - 1e-9),
        math.ceil(defaults["min_periods"] * 2 * math.pi / (omega * T) - 1e-9),
    )
    while True:
        n = max(1, round(k * n_lap / step))
        cands = [
            m
            for m in range(max(1, n - n_lap), n + n_lap + 1)
            if 2 <= m % n_lap <= n_lap - 2 and m >= defaults["min_periods"]
        ]
        if cands:
            n = min(cands, key=lambda m: (abs(m - k * n_lap / step), m))
            return n * step / n_lap, n_lap * T
        n_lap += 1


def _expand_group(g, i, const, rig, defaults, src):
    where = f"{src}: [[group]] #{i + 1}"
    scene = g.get("scene")
    if scene not in schema.scene_names():
        raise ConfigError(f"{where}: scene must be one of {schema.scene_names()}, got {scene!r}")
    sc = schema.scene(scene)
    known = {
        "scene",
        "velocity",
        "plowed_mass",
        "plow_mass",
        "amplitude",
        "wavenumbers",
        "omega_over_omega_c",
        "modes",
        "snap",
        "format",
        "sample_rate",
        "n_laps",
        "n_periods",
        "prefix",
        "internal_rate",
        "method",
        "count",
        "duration",
        "saturation_amplitude",
        "drift",
        "coarsening",
    }
    unknown = sorted(set(g) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}")
    v = _num(g, "velocity", where)
    L = rig.track_length
    fs = _num(g, "sample_rate", where, defaults["sample_rate"])
    fmts = g.get("format", defaults["format"])
    fmts = [fmts] if isinstance(fmts, str) else list(fmts)
    for f in fmts:
        if f not in FORMATS:
            raise ConfigError(f"{where}: format must be one of {FORMATS}, got {f!r}")
    free = sc.rig == "arm"
    if free:
        m = _num(g, "plow_mass", where)
        M = m / const.mu
    else:
        M = _num(g, "plowed_mass", where)
        m = float("nan")
    ks = []
    if "wavenumbers" in g:
        ks = [float(k) for k in g["wavenumbers"]]
    elif "omega_over_omega_c" in g:
        wc = float(omega_c(v, M, const))
        ks = [r * wc / v for r in g["omega_over_omega_c"]]
    elif "modes" in g:
        ks = [2 * math.pi * int(j) / L for j in g["modes"]]
    elif not sc.excited:
        ks = [float("nan")] * int(g.get("count", 1))
    else:
        raise ConfigError(f"{where}: give one of 'wavenumbers', 'omega_over_omega_c', 'modes'")
    snap = g.get("snap", sc.simulate["snap"])
    prefix = g.get("prefix", sc.simulate["run_id_prefix"])
    runs = []
    for n, k in enumerate(ks):
        fmt = fmts[n % len(fmts)]
        if free:
            laps = int(g.get("n_laps", defaults["n_laps"]))
            if laps < 2:
                raise ConfigError(f"{where}: n_laps must be >= 2, got {laps}")
            kk = _snap(k, snap if snap != "none" else "mode", L, where) if sc.excited else k
            tag = f"j{round(kk * L / (2 * math.pi)):02d}" if sc.excited else "flat"
            rid = f"{prefix}-m{m:.2f}-v{v:.2f}-{tag}" + ("" if sc.excited else f"-{n + 1}")
            amp = (
                float(g.get("amplitude", defaults[sc.simulate["amplitude"]])) if sc.excited else 0.0
            )
            method = str(g.get("method", defaults["method"]))
            rate = _free_step(
                f"{where} ({rid})",
                scene,
                m,
                v,
                kk,
                fs,
                g.get("internal_rate", defaults["internal_rate"]),
                method,
                const,
                L,
            )
            sat = _num(
                g, "saturation_amplitude", where, defaults["saturation_amplitude"], positive=False
            )
            if sat < 0:
                raise ConfigError(
                    f"{where}: field 'saturation_amplitude' must be >= 0, got {sat!r}"
                )
            drift = g.get("drift", True)
            if not isinstance(drift, bool):
                raise ConfigError(f"{where}: field 'drift' must be true or false, got {drift!r}")
            coarse = _coarsening(g, where, sat)
            runs.append(
                RunSpec(
                    run_id=rid,
                    scene=scene,
                    velocity=v,
                    duration=laps * L / v,
                    sample_rate=fs,
                    format=fmt,
                    plowed_mass=M,
                    plow_mass=m,
                    amplitude=amp,
                    wavenumber=kk,
                    n_laps=laps,
                    internal_rate=rate,
                    method=method,
                    saturation_amplitude=sat,
                    drift=drift,
                    coarsening=coarse,
                )
            )
        else:
            if not k > 0:
                raise ConfigError(f"{where}: wavenumber {k!r} must be > 0")
            if snap == "laps" and sc.simulate["whole_laps"]:
                kk, dur = _whole_laps(k, v, L, defaults)
            else:
                kk = _snap(k, snap, L, where)
                dur = _duration(v * kk, g, defaults)
            if "duration" in g:
                dur = float(g["duration"])
            omega = v * kk
            if omega / (2 * math.pi) > 0.4 * fs:
                raise ConfigError(
                    f"{where}: excitation {omega / 2 / math.pi:.2f} Hz is too close to "
                    f"Nyquist at sample_rate {fs} Hz"
                )
            amp_default = defaults[sc.simulate["amplitude"]]
            rid = f"{prefix}-M{M:.2f}-v{v:.2f}-k{kk:06.2f}"
            runs.append(
                RunSpec(
                    run_id=rid,
                    scene=scene,
                    velocity=v,
                    duration=min(dur, defaults["max_duration"]),
                    sample_rate=fs,
                    format=fmt,
                    plowed_mass=M,
                    amplitude=float(g.get("amplitude", amp_default)),
                    wavenumber=kk,
                )
            )
    return runs


def _explicit_run(r, i, const, rig, defaults, src):
    where = f"{src}: [[run]] #{i + 1}"
    known = {f.name for f in fields(RunSpec)}
    unknown = sorted(set(r) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}")
    if r.get("scene") not in schema.scene_names():
        raise ConfigError(
            f"{where}: scene must be one of {schema.scene_names()}, got {r.get('scene')!r}"
        )
    sc = schema.scene(r["scene"])
    if "run_id" not in r:
        raise ConfigError(f"{where}: field 'run_id' is required")
    d = dict(r)
    d.setdefault("sample_rate", defaults["sample_rate"])
    d.setdefault("format", defaults["format"])
    if sc.rig == "arm":
        d["plowed_mass"] = _num(d, "plow_mass", where) / const.mu
        d.setdefault("n_laps", defaults["n_laps"])
        d["duration"] = d["n_laps"] * rig.track_length / _num(d, "velocity", where)
    for key in ("velocity", "duration", "sample_rate"):
        _num(d, key, where)
    if sc.excited:
        _num(d, "wavenumber", where)
    if sc.rig != "arm":
        _num(d, "plowed_mass", where)
    if d["format"] not in FORMATS:
        raise ConfigError(f"{where}: format must be one of {FORMATS}, got {d['format']!r}")
    if sc.rig == "arm":
        d.setdefault("method", defaults["method"])
        d.setdefault("saturation_amplitude", defaults["saturation_amplitude"])
        if _num(d, "saturation_amplitude", where, positive=False) < 0:
            raise ConfigError(
                f"{where}: field 'saturation_amplitude' must be >= 0, got "
                f"{d['saturation_amplitude']!r}"
            )
        d["coarsening"] = _coarsening(d, where, float(d["saturation_amplitude"]))
        d["internal_rate"] = _free_step(
            f"{where} ({d['run_id']})",
            d["scene"],
            _num(d, "plow_mass", where),
            float(d["velocity"]),
            float(d.get("wavenumber", float("nan"))),
            float(d["sample_rate"]),
            d.get("internal_rate", defaults["internal_rate"]),
            d["method"],
            const,
            rig.track_length,
        )
    return RunSpec(**d)


def _check_adc_range(spec, const, rig, sens, src):
    """Refuse a stage run whose expected force or stage signal reaches the ADC's rails.

    The deterministic part only (mean lift mu g <M>, the excitation's |H| A_y or |G| A_h, the
    track's unevenness at its peak), so that a campaign fails before any file is written; the
    noise's peaks, and the free runs' growth, are checked sample by sample when the run is
    rendered (``washfit.simulate.channels``).
    """
    sc = schema.scene(spec.scene)
    if sc.rig != "stage":
        return
    w = spec.velocity * spec.wavenumber
    # the force follows the stage (H) when the stage moves the blade, else the ripple (G)
    moving = sc.reference == "plow_height"
    tf = transfer_H if moving else transfer_G
    swing = abs(complex(tf(w, spec.velocity, spec.plowed_mass, const))) * spec.amplitude
    # the lap disturbance's harmonics fall as 1/j with total rms lap_disturbance (sensors.py)
    j = np.arange(1, int(sens.lap_harmonics) + 1)
    track = sens.lap_disturbance * np.sum(1 / j) / np.sqrt(np.sum(1 / j**2) / 2) if j.size else 0.0
    mean = const.mu * const.g * spec.plowed_mass
    limit = qc.ADC_FULL_SCALE - qc.RAIL_TOLERANCE
    expected = {
        "force_a": (rig.load_share * mean, rig.load_share * (swing + track)),
        "force_b": ((1 - rig.load_share) * mean, (1 - rig.load_share) * (swing + track)),
    }
    if moving:
        expected["stage_command"] = (0.0, spec.amplitude)
    for name, (centre, amp) in expected.items():
        cal = rig.calibrations[name]
        peak = max(
            abs((centre + amp - cal["offset"]) / cal["slope"]),
            abs((centre - amp - cal["offset"]) / cal["slope"]),
        )
        if peak >= limit:
            what = "plowed_mass" if name != "stage_command" and mean > amp else "amplitude"
            raise ConfigError(
                f"{src}: run {spec.run_id}: channel '{name}' would reach {peak:.3g} V, beyond the "
                f"ADC range +-{qc.ADC_FULL_SCALE:g} V (expected {centre:.3g} +- {amp:.3g} "
                f"{cal['physical_unit']} at calibration_slope {cal['slope']!r} "
                f"{cal['physical_unit']}/V): the file would be clipped; lower {what} "
                f"(plowed_mass {spec.plowed_mass:g} kg, amplitude {spec.amplitude:g} m) or change "
                f"[rig] calibrations.{name}"
            )


def load_config(config):
    """Read and validate a simulator campaign config.

    Parameters
    ----------
    config : str, path-like, dict or CampaignConfig
        A TOML file, its parsed content, or an already validated config.

    Returns
    -------
    CampaignConfig

    Raises
    ------
    ConfigError
        When the file cannot be read or parsed, or a field is missing, unknown or out of range;
        the message names the file and the field.
    """
    if isinstance(config, CampaignConfig):
        return config
    if isinstance(config, dict):
        cfg, src = config, "<dict>"
    else:
        src = str(config)
        try:
            with open(config, "rb") as fh:
                cfg = tomllib.load(fh)
        except OSError as exc:
            raise ConfigError(f"{src}: cannot read the config ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{src}: not valid TOML ({exc})") from None
    unknown = sorted(
        set(cfg)
        - {
            "campaign",
            "truth",
            "rig",
            "sensors",
            "defaults",
            "group",
            "run",
            "scans",
            "sand_variation",
        }
    )
    if unknown:
        raise ConfigError(f"{src}: unknown section(s) {unknown}")
    camp = cfg.get("campaign", {})
    name = str(camp.get("name", Path(src).stem if src != "<dict>" else "simulated"))
    seed = camp.get("seed", 0)
    if not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{src}: [campaign] seed must be a non-negative integer, got {seed!r}")
    const = _section(cfg, "truth", Constants, src)
    for key in ("mu", "chi", "B0", "C0", "rho", "g"):
        if not getattr(const, key) > 0:
            raise ConfigError(f"{src}: [truth] {key} must be > 0, got {getattr(const, key)!r}")
    if not 0 < const.chi <= 1:
        raise ConfigError(f"{src}: [truth] chi must be in (0, 1], got {const.chi!r}")
    rig = _section(cfg, "rig", RigConfig, src)
    sensors = _section(cfg, "sensors", SensorConfig, src)
    sand = _sand_section(cfg, const, src)
    defaults = dict(_DEFAULTS)
    extra = sorted(set(cfg.get("defaults", {})) - set(_DEFAULTS))
    if extra:
        raise ConfigError(
            f"{src}: [defaults] has unknown field(s) {extra}; known: {sorted(_DEFAULTS)}"
        )
    defaults.update(cfg.get("defaults", {}))
    runs = []
    for i, g in enumerate(cfg.get("group", [])):
        runs.extend(_expand_group(g, i, const, rig, defaults, src))
    for i, r in enumerate(cfg.get("run", [])):
        runs.append(_explicit_run(r, i, const, rig, defaults, src))
    for r in runs:
        _check_adc_range(r, const, rig, sensors, src)
    ids = [r.run_id for r in runs]
    dup = sorted({x for x in ids if ids.count(x) > 1})
    if dup:
        raise ConfigError(f"{src}: duplicate run_id(s) {dup}")
    from washfit.simulate.scans import scan_specs

    scans = scan_specs(cfg.get("scans", []), rig.track_length, src)
    if not runs and not scans:
        raise ConfigError(f"{src}: no [[group]], [[run]] or [[scans]]: nothing to simulate")
    return CampaignConfig(
        name=name,
        seed=int(seed),
        constants=const,
        rig=rig,
        sensors=sensors,
        runs=tuple(runs),
        source=src,
        scans=scans,
        sand=sand,
    )


def _sand_section(cfg, const, src):
    """``[sand_variation]``, checked so that a draw stays physical out to SAND_MARGIN sd."""
    sand = _section(cfg, "sand_variation", SandVariation, src)
    for name, rel in sand.relative_sd(const).items():
        key = name if name in ("chi", "mu") else f"{name}_relative"
        if SAND_MARGIN * rel >= 1:
            raise ConfigError(
                f"{src}: [sand_variation] {key} = {getattr(sand, key)!r} is too wide: "
                f"{SAND_MARGIN:g} standard deviations below the truth would make "
                f"{name} negative"
            )
    if const.chi + SAND_MARGIN * sand.chi > 1:
        raise ConfigError(
            f"{src}: [sand_variation] chi = {sand.chi!r} is too wide for [truth] chi = "
            f"{const.chi!r}: {SAND_MARGIN:g} standard deviations above it exceed "
            f"chi = 1 (a run's imprint cannot be deeper than the plow's dip)"
        )
    return sand
