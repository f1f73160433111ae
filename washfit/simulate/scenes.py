"""The four scenes as physical signals (SI units) on the DAQ's time grid.

Each scene function returns a :class:`PhysicalRecord`: the plow height, the lift (stage scenes),
the bed height under each telemeter's spot, the lap passages, and the exact truth of the run.

Geometry: the tip is at x(t) = x_start + v t (unwrapped). The front telemeter sees the bed at
x + d_front, which the tip meets d_front / v later; the rear one sees x - d_rear, which the tip
left d_rear / v earlier: h_rear(t) = h_n(t - d_rear / v) in the tip's frame.

Stage scenes: lift f_l = mu g M + b (h_{n-1} - y) + c (h_{n-1}' - y') + f_track + f_granular with
the mass balance M' = rho v (h_{n-1} - chi y) - q integrated from the start of the plow's motion
(a pre-roll before the record: the mean mass shift and slow terms are in the record, not only the
steady sinusoid). The sinusoidal parts are integrated analytically, the roughness through its
exact cumulative integral on a fine grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from washfit.records import schema
from washfit.simulate import freeplow, sensors
from washfit.simulate.truth import (
    lift_coefficients,
    sigma_delay,
    sigma_paper,
    track_modes,
    transfer_G,
    transfer_H,
)
from washfit.stats.pattern import wavelength_per_bed

__all__ = ["PhysicalRecord", "Track", "free_plow", "imposed_flat", "rippled_horizontal"]


@dataclass
class Track:
    """The campaign's track: unevenness (force vs x) shared by all runs.

    Attributes
    ----------
    length : float
        L. [m]
    k_dist, a_dist, phi_dist : ndarray
        Lap harmonics of the force disturbance: wavenumber [m-1], amplitude [N], phase [rad].
    """

    length: float
    k_dist: np.ndarray
    a_dist: np.ndarray
    phi_dist: np.ndarray

    def force(self, x):
        """Track-unevenness force at (unwrapped) positions x. [N]"""
        x = np.asarray(x, float)
        out = np.zeros_like(x)
        for k, a, p in zip(self.k_dist, self.a_dist, self.phi_dist):  # a few harmonics
            out += a * np.cos(k * x + p)
        return out


@dataclass
class PhysicalRecord:
    """Physical signals of one run on the DAQ grid (SI units)."""

    time: np.ndarray
    plow_height: np.ndarray
    bed_front: np.ndarray
    bed_rear: np.ndarray
    pulse_times: np.ndarray
    lift: np.ndarray | None = None
    truth: dict = field(default_factory=dict)


def _grid(spec):
    # whole samples covering at least the requested duration (so n_periods >= the minimum)
    n = int(np.ceil(spec.duration * spec.sample_rate - 1e-6))
    return np.arange(n) / spec.sample_rate


def _pulses(x_start, v, duration, L):
    first = math.ceil(x_start / L + 1e-12)
    last = math.floor((x_start + v * duration) / L)
    return (np.arange(first, last + 1) * L - x_start) / v


class _Rough:
    """A periodic roughness profile r(x), its x-derivative and its cumulative integral."""

    def __init__(self, grid, L):
        self.L = L
        self.r = grid
        n = grid.size
        dx = L / n
        self.dr = (np.roll(grid, -1) - np.roll(grid, 1)) / (2 * dx)
        # exact integral of the linear interpolant; zero mean, so it is periodic too
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (grid + np.roll(grid, -1)) * dx)])
        self.cum = cum[:-1]
        self.per_lap = cum[-1]

    def h(self, x):
        return sensors.periodic_interp(x, self.r, self.L)

    def slope(self, x):
        return sensors.periodic_interp(x, self.dr, self.L)

    def integral(self, x):
        # integral from 0 to x (unwrapped), ~0 per lap
        x = np.asarray(x, float)
        laps = np.floor(x / self.L)
        return sensors.periodic_interp(x, self.cum, self.L) + laps * self.per_lap


def _phase(spec, rng):
    # the run's phase as configured, else drawn (one draw from the run's random source)
    return spec.phase if np.isfinite(spec.phase) else rng.uniform(0, 2 * np.pi)


def _stage_excitation(spec, rig, rng):
    """DAQ time grid t [s], v [m s-1], amplitude A [m], k [m-1], omega = v k [rad s-1], phase
    phi [rad] and the lead-in t_pre [s] before the record of a stage scene."""
    t = _grid(spec)
    v, A, k = spec.velocity, spec.amplitude, spec.wavenumber
    w = v * k
    phi = _phase(spec, rng)
    t_pre = max(2.0, 2 * rig.telemeter_rear_offset / v)
    return t, v, A, k, w, phi, t_pre


def _stage_common(
    spec, rig, sens, const, rng, track, y, ydot, y_int, h_fn, h_slope, h_int, t_pre, t
):
    """Lift on the stage from y (and its derivative/integral) and the bed met h."""
    v = spec.velocity
    b, c, _ = lift_coefficients(v, spec.plowed_mass, const)
    x = rig.start_position + v * t
    h = h_fn(x)
    hdot = v * h_slope(x)
    x0 = rig.start_position - v * t_pre
    # mass balance from the start of motion at t = -t_pre: dM = rho v int(h - chi y) dt - q t
    dM = (
        const.rho * (h_int(x) - h_int(x0))
        - const.rho * v * const.chi * y_int
        - sens.sand_loss_rate * (t + t_pre)
    )
    M0 = spec.plowed_mass - np.mean(dM)  # <M> is the record's mean mass
    lift = const.mu * const.g * (M0 + dM) + b * (h - y) + c * (hdot - ydot)
    lift = lift + track.force(x)
    return lift, x


def imposed_flat(spec, rig, sens, const, rng, track, rough_front, rough_rear):
    """Stage moved as y = A_y cos(omega t + phi) on a bed flattened every lap.

    Parameters
    ----------
    spec : RunSpec
        The run.
    rig : RigConfig
        Geometry.
    sens : SensorConfig
        Sensor effects (granular noise, sand loss).
    const : Constants
        Truth.
    rng : numpy.random.Generator
        Random source of the run.
    track : Track
        Track unevenness.
    rough_front, rough_rear : ndarray
        Roughness of the bed met and of the plowed surface, on a fine grid over the track. [m]

    Returns
    -------
    PhysicalRecord
    """
    t, v, A, _k, w, phi, t_pre = _stage_excitation(spec, rig, rng)
    y = A * np.cos(w * t + phi)
    ydot = -A * w * np.sin(w * t + phi)
    y_int = A / w * (np.sin(w * t + phi) - np.sin(-w * t_pre + phi))
    rf = _Rough(rough_front, rig.track_length)
    lift, x = _stage_common(
        spec, rig, sens, const, rng, track, y, ydot, y_int, rf.h, rf.slope, rf.integral, t_pre, t
    )
    H = complex(transfer_H(w, v, spec.plowed_mass, const))
    F = H * A * np.exp(1j * phi)
    noise, se = _granular(rng, sens, abs(H) * A, w, spec, t.size)
    lift = lift + noise
    rr = _Rough(rough_rear, rig.track_length)
    dr = rig.telemeter_rear_offset / v
    bed_rear = const.chi * A * np.cos(w * (t - dr) + phi) + rr.h(x - rig.telemeter_rear_offset)
    bed_front = rf.h(x + rig.telemeter_front_offset)
    b, c, P = lift_coefficients(v, spec.plowed_mass, const)
    truth = {
        "H_re": H.real,
        "H_im": H.imag,
        "H_stderr_expected": se / A,
        "G_re": float(np.real(transfer_G(w, v, spec.plowed_mass, const))),
        "G_im": float(np.imag(transfer_G(w, v, spec.plowed_mass, const))),
        "chi": const.chi,
        "chi_phase": 0.0,
        "b": float(b),
        "c": float(c),
        "P": float(P),
        "Y_re": A * math.cos(phi),
        "Y_im": A * math.sin(phi),
        "F_re": F.real,
        "F_im": F.imag,
        "mean_lift": float(const.mu * const.g * spec.plowed_mass),
    }
    return _stage_record(spec, rig, v, t, y, bed_front, bed_rear, lift, truth)


def rippled_horizontal(spec, rig, sens, const, rng, track, rough_front, rough_rear):
    """Stage held at y = 0 over a shaped ripple h_{n-1} = A_h cos(k x + phi), k = 2 pi j / L.

    The ripple is re-shaped ahead of the plow every lap (as the imposed_flat bed is flattened),
    so a run may last several laps; the plowed bed behind is flat (h_n = chi y = 0).

    Parameters
    ----------
    spec, rig, sens, const, rng, track, rough_front, rough_rear
        As :func:`imposed_flat`.

    Returns
    -------
    PhysicalRecord
    """
    t, v, A, k, w, phi, t_pre = _stage_excitation(spec, rig, rng)
    rf = _Rough(rough_front, rig.track_length)
    zero = np.zeros_like(t)

    def h_fn(x):
        return A * np.cos(k * x + phi) + rf.h(x)

    def h_slope(x):
        return -A * k * np.sin(k * x + phi) + rf.slope(x)

    def h_int(x):
        return A / k * np.sin(k * x + phi) + rf.integral(x)

    lift, x = _stage_common(
        spec, rig, sens, const, rng, track, zero, zero, zero, h_fn, h_slope, h_int, t_pre, t
    )
    Gc = complex(transfer_G(w, v, spec.plowed_mass, const))
    noise, se = _granular(rng, sens, abs(Gc) * A, w, spec, t.size)
    lift = lift + noise
    rr = _Rough(rough_rear, rig.track_length)
    bed_front = h_fn(x + rig.telemeter_front_offset)
    bed_rear = rr.h(x - rig.telemeter_rear_offset)
    # in the tip's frame h_{n-1}(t) = A cos(w t + k x_start + phi)
    ph = k * rig.start_position + phi
    b, c, P = lift_coefficients(v, spec.plowed_mass, const)
    truth = {
        "G_re": Gc.real,
        "G_im": Gc.imag,
        "G_stderr_expected": se / A,
        "b": float(b),
        "c": float(c),
        "P": float(P),
        "Hprev_re": A * math.cos(ph),
        "Hprev_im": A * math.sin(ph),
        "mean_lift": float(const.mu * const.g * spec.plowed_mass),
    }
    return _stage_record(spec, rig, v, t, zero, bed_front, bed_rear, lift, truth)


def _stage_record(spec, rig, v, t, y, bed_front, bed_rear, lift, truth):
    # A stage-driven scene's record: its samples, the lap pulses of the run, its truth.
    return PhysicalRecord(
        time=t,
        plow_height=y,
        bed_front=bed_front,
        bed_rear=bed_rear,
        pulse_times=_pulses(rig.start_position, v, spec.duration, rig.track_length),
        lift=lift,
        truth=truth,
    )


def _granular(rng, sens, signal_amplitude, omega, spec, n):
    """Coloured granular noise giving a relative stderr of the signal's complex amplitude."""
    rel = sens.granular_relative_scatter
    if rel <= 0 or n == 0:
        return np.zeros(n), 0.0
    se = rel * signal_amplitude  # per component, from the whole record
    T = n / spec.sample_rate
    psd = se**2 * T  # one-sided PSD at omega: Var(Re A) = S1(f0) / T
    f0 = omega / (2 * np.pi)
    return sensors.coloured_noise(
        rng, n, psd, f0, sens.granular_corner_frequency, spec.sample_rate
    ), se


def free_plow(spec, rig, sens, const, rng, track, rough_front):
    """Free plow on the arm over many laps, from a shaped ripple (free_growth) or a rough bed.

    Parameters
    ----------
    spec : RunSpec
        The run (n_laps, internal_rate and method used).
    rig, sens, const, rng, track
        As :func:`imposed_flat`.
    rough_front : ndarray
        Initial bed roughness on a fine grid over the track. [m]

    Returns
    -------
    PhysicalRecord
    """
    v, L = spec.velocity, rig.track_length
    T = L / v
    rate = max(spec.internal_rate, spec.sample_rate)
    n = freeplow.samples_per_lap(L, v, rate)
    dt = T / n
    x_lap = rig.start_position + np.arange(n) * v * dt
    phi = _phase(spec, rng)
    rf = _Rough(rough_front, L)
    k = spec.wavenumber

    shaped = schema.scene(spec.scene).excited

    def h_init(x):
        out = rf.h(x)
        if shaped and spec.amplitude > 0:
            out = out + spec.amplitude * np.cos(k * x + phi)
        return out

    laps = int(spec.n_laps)
    t_int = np.arange(laps * n) * dt
    force = _free_force(t_int, dt, v, rig, sens, const, rng, track)
    y_int, beds = freeplow.integrate_free_plow(
        h_init(x_lap),
        spec.plow_mass,
        v,
        L,
        laps,
        force=force,
        const=const,
        method=spec.method,
        saturation=spec.saturation_amplitude,
        drift=spec.drift,
        coarsening=spec.coarsening,
    )
    t = _grid(spec)
    # DAQ grid from the integration grid (cubic: error ~ (omega dt)^4, far below the noise)
    t_all = np.concatenate([t_int, [laps * n * dt]])
    y_all = np.concatenate([y_int, [y_int[-1]]])
    spline = CubicSpline(t_all, y_all)
    same = n == round(T * spec.sample_rate) and abs(n - T * spec.sample_rate) < 1e-9
    y = y_int[: t.size] if same else spline(t)
    x = rig.start_position + v * t

    def bed_at(p, ahead):
        # the latest surface at unwrapped coordinate p: the imprint chi*y made when the tip passed
        # p (behind) or p - L (ahead), or the initial bed where the tip has not been yet
        q = p - (L if ahead else 0.0)
        made = q >= rig.start_position
        out = h_init(p)
        if not spec.drift or spec.coarsening > 0:
            out[made] = freeplow.bed_from_laps(beds, q[made], rig.start_position, L)
            return out
        tq = (q[made] - rig.start_position) / v
        out[made] = freeplow.imprint(spline(tq), const.chi, spec.saturation_amplitude)
        return out

    bed_front = bed_at(x + rig.telemeter_front_offset, ahead=True)
    bed_rear = bed_at(x - rig.telemeter_rear_offset, ahead=False)
    truth = {
        "plow_mass": spec.plow_mass,
        "samples_per_lap": n,
        "integration_step": dt,
        "method": spec.method,
    }
    if spec.saturation_amplitude > 0:  # (absent for the linear model: its truth is unchanged)
        truth["saturation_amplitude"] = spec.saturation_amplitude
        if shaped:
            # the shaped mode's plateau (bed amplitude) where the clip's loss balances sigma
            sd_ = sigma_delay(spec.wavenumber, spec.plow_mass, v, L, const)[0]
            truth["saturated_bed_amplitude"] = freeplow.saturated_amplitude(
                sd_, spec.saturation_amplitude
            )
    truth["drift_switched_off"] = not spec.drift
    truth.update(_bed_pattern_truth(spec, y_int, n, beds, L, const, rig.start_position))
    truth.update(_free_truth(spec, beds, shaped, L, const))
    return PhysicalRecord(
        time=t,
        plow_height=y,
        bed_front=bed_front,
        bed_rear=bed_rear,
        pulse_times=_pulses(rig.start_position, v, spec.duration, L),
        truth=truth,
    )


def _free_force(t_int, dt, v, rig, sens, const, rng, track):
    """Force on the free plow besides the sand's: the track's, granular noise, sand loss. [N]"""
    force = track.force(rig.start_position + v * t_int)
    if sens.free_force_rms > 0:
        a = sensors.ar1_coefficient(sens.granular_corner_frequency, 1 / dt)
        e = rng.standard_normal(t_int.size) * sens.free_force_rms * np.sqrt(1 - a * a)
        from scipy.signal import lfilter

        force = (
            force
            + lfilter([1.0], [1.0, -a], e, zi=[a * rng.standard_normal() * sens.free_force_rms])[0]
        )
    if sens.sand_loss_rate > 0:
        # sand lost at the edges: dM' = -q, i.e. a force ramp -mu g q t on the plow
        force = force - const.mu * const.g * sens.sand_loss_rate * t_int
    return force


def _bed_pattern_truth(spec, y_int, n, beds, L, const, start):
    """The noiseless beds' pattern wavelength per bed (the analysis' estimator), and the
    coarsening's share and onset when the bed coarsens.

    Bed b is the surface the tip left over lap b of the lap pulses (what the rear telemeter reads
    as bed b, :data:`washfit.free.freeplow.SOURCES`): cut at the pulse, not at the integration's
    lap start, since a drifting or coarsening bed differs across its seam.
    """
    first = math.ceil(start / L + 1e-12)  # the first pulse's lap (:func:`_pulses`)
    laps = beds.shape[0] - 1
    grid = np.arange(n) * (L / n)
    rows = np.full((laps + 1, n), np.nan)
    for b in range(1, laps + 1):
        p0 = (first + b - 1) * L
        if p0 + L <= start + laps * L + 1e-9:
            rows[b] = freeplow.bed_from_laps(beds, p0 + grid, start, L)
    A = 2.0 / n * np.fft.rfft(np.nan_to_num(rows), axis=1)
    k = 2 * np.pi * np.arange(A.shape[1]) / L
    band = np.flatnonzero((k >= 10.0 * (1 - 1e-9)) & (k <= 125.0 * (1 + 1e-9)))
    peak, centroid = wavelength_per_bed(k, A, band)
    whole = np.isfinite(rows[:, 0])
    out = {
        # index b is bed b (None: no whole lap of the pulses made it)
        "bed_wavelength": [float(x) if w else None for x, w in zip(peak, whole, strict=True)],
        "bed_wavelength_centroid": [
            float(x) if w else None for x, w in zip(centroid, whole, strict=True)
        ],
    }
    if spec.coarsening > 0:
        lap = freeplow.coarsening_onset(y_int, n, const.chi, spec.saturation_amplitude)
        out["coarsening"] = spec.coarsening
        # the first integration lap whose bed is coarsened (0-based; None: the bed never
        # reached half the saturation amplitude)
        out["coarsening_onset_lap"] = lap
    return out


def _free_truth(spec, beds, shaped, L, const):
    """Truth of a free run: the shaped mode's growth, the fastest track mode, the dominant one."""
    v, k, laps = spec.velocity, spec.wavenumber, int(spec.n_laps)
    truth = {}
    if shaped:
        j = round(k * L / (2 * np.pi))
        sd, drift = sigma_delay(k, spec.plow_mass, v, L, const)
        amps = np.abs(freeplow.lap_amplitudes(beds, j))
        if not spec.drift:
            drift = 0.0  # (to the delay system's second order: ~1e-3 rad a lap)
        truth.update(
            {
                "sigma": float(sigma_paper(k, spec.plow_mass, v, const)),
                "sigma_delay": sd,
                "phase_drift_per_lap": drift,
                # the crests' shift per lap, positive along the plow's travel [m]
                "drift": -drift / k,
                "mode": j,
                "wavenumber": k,
                "amplitude_per_lap": amps.tolist(),
                "sigma_simulated": (
                    float(np.mean(np.diff(np.log(amps))[3:])) if laps > 3 else float("nan")
                ),
            }
        )
    ks = track_modes(L, 10.0, 125.0)  # the paper's k domain (docs/physics.md)
    sig = sigma_paper(ks, spec.plow_mass, v, const)
    best = int(np.argmax(sig))
    # dominant mode of the noiseless final bed inside the paper's k domain (10-125 m-1): below
    # it the lap disturbance and the near-neutral long waves (sigma -> 0 at k -> 0) dominate
    spec_final = np.abs(np.fft.rfft(beds[-1] - beds[-1].mean()))
    jj = np.arange(spec_final.size)
    inside = (2 * np.pi * jj / L >= 10.0) & (2 * np.pi * jj / L <= 125.0)
    jdom = int(jj[inside][np.argmax(spec_final[inside])])
    _, drift_star = sigma_delay(ks[best], spec.plow_mass, v, L, const)
    truth.update(
        {
            "drift_k_star_track": -drift_star / ks[best] if spec.drift else 0.0,
            "k_star_track": float(ks[best]),
            "sigma_max_track": float(sig[best]),
            "k_dominant_simulated": 2 * np.pi * jdom / L,
        }
    )
    # free_growth: did the shaped ripple grow; free_flat: is the bed unstable at this (m, v)
    top = truth["sigma"] if shaped else sig[best]
    truth["growth"] = "grew" if top > 0 else "decayed"
    return truth
