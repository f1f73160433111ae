"""Optimal design of a campaign's next runs: which runs shrink a target's variance most.

The global model of a campaign (:func:`washfit.model.models.H_law`, the constants θ = (B0, C0, v0,
P)) and the telemeter and mean-lift measurements (χ, μ) give, for a run at (v, ⟨M⟩, ω) with
per-component standard error s of H, the Fisher information

    I(run) = (∂H/∂θ)ᵀ (∂H/∂θ) / s²  (real and imaginary parts)  ⊕  diag(1/s_χ², 1/s_μ²)

in the basis (B0, C0, v0, P, χ, μ) (:data:`BASIS`). A campaign's information is the sum over its
runs; the Cramér–Rao variance of a target t(θ) is gᵀ F⁻¹ g with g = ∂t/∂θ (the delta method:
v_c and k* through :func:`washfit.model.stability.critical_velocity`, ρ = P/(μ g χ)). Choosing the
next N runs is then a c-optimal (one target; a weighted set is the sum of the targets' relative
variances) or D-optimal (log det F) design over a feasible candidate grid: greedy choice, then a
Fedorov exchange until no swap improves the criterion (:func:`choose_runs`).

Each candidate's excitation is placed between lap harmonics on a record of whole laps
(:func:`whole_lap_record`): with N laps the record's resolution in k is 2π/(N L), the lap
harmonics lie on multiples of N bins, and n whole periods with n mod N in [2, N − 2] are exactly
orthogonal to the track's unevenness and at least two resolutions from it.

The noise of a new run is the campaign's own: the per-component stderr over |H| of its runs
(:func:`relative_noise`), optionally scaled with duration as (T_ref/T)^e. washfit's simulator
scales its granular noise per record (e = 0: a longer record buys nothing); white force noise
would be e = 1/2. The sand's run-to-run spread (random effects, as the laws' fit models it: each
run's b, c and P are the campaign's times (1 + u), u ~ N(0, τ²)) is added when given
(``spreads``): Re H gets the variance b² τ_B0², Im H gets (Im H)² τ_P² + (c ω)² τ_C0², and a run's
χ and μ their spreads τ_χ², τ_μ². Such variance does not average down within a run: only more
runs shrink it. Every result says whether it was included.

Functions are pure (numpy in, numpy or pandas out); nothing here fits or writes files.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from washfit.core.errors import WashfitError
from washfit.core.glossary import G as GRAVITY
from washfit.model.models import G_law, H_law, H_law_jacobian, omega_c_law
from washfit.records import schema

__all__ = [
    "BASIS",
    "TARGETS",
    "DesignError",
    "campaign_information",
    "candidate_grid",
    "choose_runs",
    "criterion",
    "design_scenes",
    "force_peak",
    "information_shares",
    "lift_limit",
    "order_by_gain",
    "parse_targets",
    "plan",
    "predicted_stderr",
    "relative_noise",
    "run_information",
    "target_gradient",
    "target_value",
    "whole_lap_record",
]

#: Parameters of the Fisher information, in this order everywhere. [kg m-1 s-1, m2 kg-1, m s-1,
#: N m-2, 1, 1]
BASIS = ("B0", "C0", "v0", "P", "chi", "mu")
#: Targets a design can minimise the variance of (v_c and k_star at a plow mass).
TARGETS = ("B0", "C0", "v0", "v_c", "k_star")


def design_scenes():
    """Scenes a design can choose: those the scene registry feeds to the ``fisher`` stage.

    In the shipped registry: imposed_flat (H, χ, μ) and rippled_horizontal (G, which informs the
    constants only when the analysis fits G with H, ``use_g``).
    """
    return schema.scenes_feeding("fisher")


def _yields(scene, ratio):
    """Whether a scene's runs yield `ratio` ("H", "G", "chi", "mu"), per the scene registry."""
    return ratio in schema.scene(scene).ratios


def _kinds(scenes):
    """Per row: is it a G run, and does it measure χ (both from the scene registry)."""
    names = np.asarray(scenes, dtype=object)
    uniq = set(names.tolist())
    bad = sorted(n for n in uniq if n not in design_scenes())
    if bad:
        raise DesignError(
            f"scene(s) {bad}: a design chooses among {design_scenes()} (the scene "
            "registry's scenes feeding the fisher stage)"
        )
    is_g = np.array([_yields(n, "G") for n in names], bool)
    has_chi = np.array([_yields(n, "chi") for n in names], bool)
    return is_g, has_chi


class DesignError(WashfitError, ValueError):
    """A design cannot be made: a target undetermined, an empty feasible grid, bad inputs."""


# ----------------------------------------------------------------------------- candidates
def whole_lap_record(
    wavenumber, velocity, track_length, min_periods=8, min_duration=30.0, min_laps=4, guard=2
):
    """An excitation near `wavenumber` on a record of whole laps, between lap harmonics.

    Parameters
    ----------
    wavenumber : float
        Wanted excitation wavenumber k = ω/v. [m-1]
    velocity : float
        Plow velocity. [m s-1]
    track_length : float
        Track length L. [m]
    min_periods : int
        Fewest excitation periods in the record. [1]
    min_duration : float
        Shortest record. [s]
    min_laps : int
        Fewest laps (the lap harmonics need a few laps to be resolved at all). [1]
    guard : int
        Fewest resolutions 2π/(N L) between the excitation and any lap harmonic. [1]

    Returns
    -------
    dict
        ``wavenumber`` [m-1], ``omega`` [rad s-1], ``n_laps`` [1], ``n_periods`` [1],
        ``duration`` [s], ``harmonic_distance`` (resolutions to the nearest lap harmonic) [1],
        ``between`` (j, j + 1: the lap harmonics it lies between) [1].

    Raises
    ------
    DesignError
        When an input is not finite and positive.
    """
    for name, x in (
        ("wavenumber", wavenumber),
        ("velocity", velocity),
        ("track_length", track_length),
    ):
        if not (math.isfinite(x) and x > 0):
            raise DesignError(f"{name}: must be finite and > 0, got {x!r}")
    lap = track_length / velocity
    step = 2 * math.pi / track_length
    # laps for the shortest record, for the fewest periods (k L / 2π periods a lap), and enough
    # bins per lap (N >= 2 guard) that a bin between harmonics exists at all
    n_lap = max(
        int(min_laps),
        2 * int(guard),
        math.ceil(min_duration / lap - 1e-9),
        math.ceil(min_periods * 2 * math.pi / (wavenumber * track_length) - 1e-9),
    )
    while True:
        ideal = wavenumber * n_lap / step  # periods in n_lap laps
        lo, hi = max(1, math.floor(ideal) - n_lap), math.ceil(ideal) + n_lap
        cands = [
            n for n in range(lo, hi + 1) if guard <= n % n_lap <= n_lap - guard and n >= min_periods
        ]
        if cands:
            n = min(cands, key=lambda m: (abs(m - ideal), m))
            break
        n_lap += 1
    k = n * step / n_lap
    r = n % n_lap
    return {
        "wavenumber": k,
        "omega": k * velocity,
        "n_laps": n_lap,
        "n_periods": n,
        "duration": n_lap * lap,
        "harmonic_distance": float(min(r, n_lap - r)),
        "between": (n // n_lap, n // n_lap + 1),
    }


def _mode_record(wavenumber, velocity, track_length, min_periods, min_duration):
    """A shaped ripple must close on the track: k = 2πj/L, and a record of whole laps."""
    step = 2 * math.pi / track_length
    j = max(1, round(wavenumber / step))
    lap = track_length / velocity
    n_lap = max(1, math.ceil(min_duration / lap - 1e-9), math.ceil(min_periods / j - 1e-9))
    return {
        "wavenumber": j * step,
        "omega": j * step * velocity,
        "n_laps": n_lap,
        "n_periods": j * n_lap,
        "duration": n_lap * lap,
        "harmonic_distance": 0.0,
        "between": (j, j),
    }


def candidate_grid(
    velocities,
    plowed_masses,
    C0,
    v0,
    omega_ratios=None,
    omega_range=None,
    scene="imposed_flat",
    track_length=5.0,
    sample_rate=100.0,
    max_duration=300.0,
    min_periods=8,
    min_duration=30.0,
):
    """The feasible runs a design chooses from: (v, ⟨M⟩) pairs × excitations near ω/ω_c ratios.

    Parameters
    ----------
    velocities : sequence of float
        Plow velocities the rig may run. [m s-1]
    plowed_masses : sequence of float
        Plowed masses ⟨M⟩ it may hold. [kg]
    C0, v0 : float
        The campaign's constants, for ω_c = (v + v0)/(C0 ⟨M⟩)^{1/2}. [m2 kg-1], [m s-1]
    omega_ratios : sequence of float, optional
        Wanted ω/ω_c (default 16 log-spaced over 1/4 .. 4). [1]
    omega_range : (float, float), optional
        Absolute limits of ω the rig can impose (e.g. the stage's bandwidth). [rad s-1]
    scene : str
        Scene of the runs, one of :func:`design_scenes`; its registry entry says whether its
        record is whole laps between lap harmonics (``simulate.whole_laps``) or a track mode.
    track_length : float
        Track length L. [m]
    sample_rate : float
        DAQ rate (an excitation above 0.4 of it is infeasible). [Hz]
    max_duration : float
        Longest record. [s]
    min_periods : int
        Fewest excitation periods per record. [1]
    min_duration : float
        Shortest record. [s]

    Returns
    -------
    pandas.DataFrame
        One row per distinct feasible run: scene, velocity [m s-1], plowed_mass [kg], omega
        [rad s-1], wavenumber [m-1], omega_over_omega_c [1], n_laps, n_periods, duration [s],
        harmonic_distance [resolutions], harmonic_j (lap harmonic below), harmonic_j_next.

    Raises
    ------
    DesignError
        On an unknown scene, a non-positive velocity or mass, or when no run is feasible.
    """
    if scene not in design_scenes():
        raise DesignError(f"scene must be one of {design_scenes()}, got {scene!r}")
    whole_laps = bool(schema.scene(scene).simulate.get("whole_laps"))
    ratios = (
        np.geomspace(0.25, 4.0, 16) if omega_ratios is None else np.asarray(omega_ratios, float)
    )
    lo, hi = (
        (0.0, math.inf) if omega_range is None else (float(omega_range[0]), float(omega_range[1]))
    )
    if not 0 <= lo < hi:
        raise DesignError(f"omega_range: need 0 <= low < high, got {omega_range!r}")
    rows, seen = [], set()
    for v in velocities:
        for M in plowed_masses:
            if not (v > 0 and M > 0):
                raise DesignError(
                    f"velocity and plowed_mass must be > 0, got v = {v!r}, <M> = {M!r}"
                )
            wc = float(omega_c_law(v, M, C0, v0))
            for r in ratios:
                k = r * wc / v
                rec = (
                    whole_lap_record(k, v, track_length, min_periods, min_duration)
                    if whole_laps
                    else _mode_record(k, v, track_length, min_periods, min_duration)
                )
                w = rec["omega"]
                key = (round(v, 9), round(M, 9), round(w, 9))
                if (
                    key in seen
                    or not lo <= w <= hi
                    or rec["duration"] > max_duration * (1 + 1e-9)
                    or w / (2 * math.pi) > 0.4 * sample_rate
                ):
                    continue
                seen.add(key)
                rows.append(
                    (
                        scene,
                        float(v),
                        float(M),
                        w,
                        rec["wavenumber"],
                        w / wc,
                        rec["n_laps"],
                        rec["n_periods"],
                        rec["duration"],
                        rec["harmonic_distance"],
                        rec["between"][0],
                        rec["between"][1],
                    )
                )
    if not rows:
        raise DesignError(
            "no feasible run: every candidate is outside omega_range, too close to "
            "Nyquist or longer than max_duration"
        )
    return pd.DataFrame(
        rows,
        columns=[
            "scene",
            "velocity",
            "plowed_mass",
            "omega",
            "wavenumber",
            "omega_over_omega_c",
            "n_laps",
            "n_periods",
            "duration",
            "harmonic_distance",
            "harmonic_j",
            "harmonic_j_next",
        ],
    )


# ----------------------------------------------------------------------------- information
def lift_limit(rig=None):
    """Largest lift the two force sensors record before either reaches the ADC's rails. [N]

    Parameters
    ----------
    rig : washfit.simulate.config.RigConfig, optional
        Calibrations and the share of the lift on force_a (default: the simulator's rig).

    Returns
    -------
    float
        The lift at which the first of force_a, force_b reaches ±(10 V − 1 mV). [N]
    """
    from washfit.core.qc import ADC_FULL_SCALE, RAIL_TOLERANCE
    from washfit.simulate.config import RigConfig

    rig = RigConfig() if rig is None else rig
    volts = ADC_FULL_SCALE - RAIL_TOLERANCE
    out = math.inf
    for name, share in (("force_a", rig.load_share), ("force_b", 1 - rig.load_share)):
        cal = rig.calibrations[name]
        if share > 0:
            out = min(out, (volts * abs(cal["slope"]) - abs(cal["offset"])) / share)
    return out


def force_peak(
    candidates,
    values,
    rel_noise,
    amplitude=0.002,
    sample_rate=100.0,
    corner_frequency=1.0,
    lap_disturbance=0.03,
    lap_harmonics=3,
    n_sigma=5.0,
):
    """Expected largest lift of each candidate run: mean + swing + track + n_sigma noise rms.

    The noise follows the simulator's granular model (``washfit.simulate``): low-pass (AR(1))
    force noise whose density at ω gives the record's stderr ``rel_noise |H| A``; its rms over
    the whole band is then far above that stderr for a short record at ω above the corner,
    which is what makes some runs clip.

    Parameters
    ----------
    candidates : pandas.DataFrame
        scene, velocity [m s-1], plowed_mass [kg], omega [rad s-1], duration [s].
    values : dict
        The constants. [their units]
    rel_noise : float
        Per-component stderr of H over |H| of one record. [1]
    amplitude : float
        Stage amplitude A_y (or ripple A_h). [m]
    sample_rate : float
        DAQ rate. [Hz]
    corner_frequency : float
        Corner of the granular noise's low-pass. [Hz]
    lap_disturbance : float
        Rms of the track's lap-periodic force. [N]
    lap_harmonics : int
        Its harmonics (amplitudes falling as 1/j). [1]
    n_sigma : float
        Noise peaks counted, in noise rms. [1]

    Returns
    -------
    numpy.ndarray
        Largest |lift| expected over the record. [N]
    """
    from washfit.simulate.sensors import ar1_coefficient, ar1_psd

    x = _theta(values)
    w, v, M, T = (
        candidates[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass", "duration")
    )
    swing = np.abs(H_law(w, v, M, *x[:4])) * amplitude
    se = rel_noise * swing
    a = ar1_coefficient(corner_frequency, sample_rate)
    unit = ar1_psd(w / (2 * np.pi), 1.0, corner_frequency, sample_rate)
    noise_rms = np.sqrt(se**2 * T / unit) / math.sqrt(1 - a * a)
    j = np.arange(1, int(lap_harmonics) + 1)
    track = lap_disturbance * np.sum(1 / j) / math.sqrt(np.sum(1 / j**2) / 2) if j.size else 0.0
    return x[5] * GRAVITY * M + swing + track + n_sigma * noise_rms


def _theta(values):
    try:
        x = np.array([float(values[n]) for n in BASIS])
    except (KeyError, TypeError) as exc:
        raise DesignError(
            f"the design needs the constants {', '.join(BASIS)}; missing or null: {exc}"
        ) from None
    if not np.all(np.isfinite(x)) or x[3] <= 0 or x[4] <= 0 or x[5] <= 0:
        raise DesignError(
            f"the constants must be finite with P, chi, mu > 0, got {dict(zip(BASIS, x.tolist()))}"
        )
    return x


def relative_noise(runs, values):
    """Per-component stderr of H over |H| predicted by the constants, per H run of a campaign.

    Parameters
    ----------
    runs : pandas.DataFrame
        A runs table (runs.csv columns; rows with status ok or warn and a finite H are used).
    values : dict
        The constants (:data:`BASIS` names). [their units]

    Returns
    -------
    numpy.ndarray
        H_stderr / |H_law| of each usable H run. [1]

    Raises
    ------
    DesignError
        When the table has no usable H run.
    """
    h = _h_rows(runs)
    if not len(h):
        raise DesignError("the runs table has no usable run with H and H_stderr")
    x = _theta(values)
    Hm = H_law(h["omega"], h["velocity"], h["plowed_mass"], *x[:4])
    return h["H_stderr"].to_numpy(float) / np.abs(Hm)


def _modulus(w, v, M, is_g, x):
    """|H| of the H runs and |G| of the G runs predicted by the constants x. [N m-1]"""
    return np.where(is_g, np.abs(G_law(w, v, M, x[4], *x[:4])), np.abs(H_law(w, v, M, *x[:4])))


def _h_rows(runs):
    ok = runs["status"].isin(["ok", "warn"]) if "status" in runs else np.ones(len(runs), bool)
    return runs[
        ok
        & runs["scene"].isin(schema.scenes_yielding("H"))
        & np.isfinite(runs["H_re"])
        & (runs["H_stderr"] > 0)
    ]


def _effects(w, v, M, is_g, x, spreads):
    """Extra per-component variances (Re, Im) of each run from the run-to-run random effects."""
    if not spreads:
        return 0.0, 0.0
    tB, tC, tP = (float(spreads.get(k) or 0.0) for k in ("B0", "C0", "P"))
    c = x[1] * M * x[3] * v / (v + x[2]) ** 2
    resp = np.where(is_g, G_law(w, v, M, x[4], *x[:4]), H_law(w, v, M, *x[:4]))
    return (x[0] * v * tB) ** 2, (resp.imag * tP) ** 2 + (c * w * tC) ** 2


def run_information(
    design,
    values,
    rel_noise,
    chi_stderr=None,
    mu_stderr=None,
    spreads=None,
    duration_exponent=0.0,
    reference_duration=None,
):
    """Fisher information of each run of a design, in the basis :data:`BASIS`.

    Parameters
    ----------
    design : pandas.DataFrame
        Columns scene, velocity [m s-1], plowed_mass [kg], omega [rad s-1] (and duration [s]
        when `duration_exponent` is not 0).
    values : dict
        The constants where the information is evaluated. [their units]
    rel_noise : float or array_like
        Per-component stderr of H (or G) over |H| for one record. [1]
    chi_stderr, mu_stderr : float, optional
        Stderr of one run's χ (scenes yielding chi) and μ (None: no information on them). [1]
    spreads : dict, optional
        Run-to-run random effects: relative τ of ``B0``, ``C0``, ``P`` [1] and the absolute
        spreads of ``chi`` and ``mu`` [1] (None or missing keys: none).
    duration_exponent : float
        e in stderr ∝ (reference_duration / duration)^e (0: independent of the record length). [1]
    reference_duration : float, optional
        Duration at which `rel_noise` holds (required when `duration_exponent` is not 0). [s]

    Returns
    -------
    numpy.ndarray, shape (n, 6, 6)
        I of each run.

    Raises
    ------
    DesignError
        On an unknown scene or a non-positive noise.
    """
    x = _theta(values)
    w, v, M = (design[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
    is_g, has_chi = _kinds(design["scene"].to_numpy())
    r = np.broadcast_to(np.asarray(rel_noise, float), w.shape)
    if duration_exponent:
        if reference_duration is None:
            raise DesignError("duration_exponent needs reference_duration")
        r = r * (reference_duration / design["duration"].to_numpy(float)) ** duration_exponent
    if not np.all(np.isfinite(r) & (r > 0)):
        raise DesignError(f"relative noise must be finite and > 0, got {np.unique(r)[:5]}")
    n = w.size
    J = H_law_jacobian(w, v, M, *x[:4], is_g=is_g, chi=x[4])
    var = (r * _modulus(w, v, M, is_g, x)) ** 2
    extra_re, extra_im = _effects(w, v, M, is_g, x, spreads)
    Jr = J[:n] / np.sqrt(var + extra_re)[:, None]
    Ji = J[n:] / np.sqrt(var + extra_im)[:, None]
    info = np.zeros((n, 6, 6))
    info[:, :4, :4] = Jr[:, :, None] * Jr[:, None, :] + Ji[:, :, None] * Ji[:, None, :]
    sp = spreads or {}
    if chi_stderr:
        info[has_chi, 4, 4] = 1.0 / (chi_stderr**2 + float(sp.get("chi") or 0.0) ** 2)
    if mu_stderr:
        info[:, 5, 5] = 1.0 / (mu_stderr**2 + float(sp.get("mu") or 0.0) ** 2)
    return info


def campaign_information(runs, values, use_g=False, spreads=None):
    """Fisher information of a campaign's runs (each with its own measured stderr).

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table: H rows with H_stderr, χ with chi_stderr, μ with mu_stderr.
    values : dict
        The constants where it is evaluated. [their units]
    use_g : bool
        Count the G rows (rippled_horizontal; as ``fit_campaign(use_g=True)`` does).
    spreads : dict, optional
        Run-to-run random effects (see :func:`run_information`).

    Returns
    -------
    total : numpy.ndarray, shape (6, 6)
        F of the campaign.
    per_run : numpy.ndarray, shape (n, 6, 6)
        I of each run (rows of `runs`, zeros for the runs that carry no information).
    """
    x = _theta(values)
    n = len(runs)
    per = np.zeros((n, 6, 6))
    ok = (
        runs["status"].isin(["ok", "warn"]) if "status" in runs else pd.Series(True, runs.index)
    ).to_numpy()
    scene = runs["scene"].to_numpy()
    for col in ("H", "G"):
        if col == "G" and not use_g or f"{col}_re" not in runs:
            continue
        fed = [n for n in schema.scenes_yielding(col) if n in design_scenes()]
        sel = (
            ok
            & np.isin(scene, fed)
            & np.isfinite(runs[f"{col}_re"].to_numpy(float))
            & (runs[f"{col}_stderr"].to_numpy(float) > 0)
        )
        if not sel.any():
            continue
        d = runs[sel]
        Hm = _modulus(
            d["omega"].to_numpy(float),
            d["velocity"].to_numpy(float),
            d["plowed_mass"].to_numpy(float),
            np.full(len(d), col == "G"),
            x,
        )
        rel = d[f"{col}_stderr"].to_numpy(float) / Hm
        per[sel] = run_information(d, values, rel, spreads=spreads)
    for col, i in (("chi", 4), ("mu", 5)):
        if f"{col}_stderr" not in runs:
            continue
        s = runs[f"{col}_stderr"].to_numpy(float)
        use = ok & np.isfinite(runs[col].to_numpy(float)) & np.isfinite(s) & (s > 0)
        if col == "chi":
            use &= np.isin(scene, schema.scenes_yielding("chi"))
        tau = float((spreads or {}).get(col) or 0.0)
        per[use, i, i] += 1.0 / (s[use] ** 2 + tau**2)
    return per.sum(axis=0), per


# ----------------------------------------------------------------------------- targets
def _stability_target(name, x, plow_mass, domain):
    from washfit.model.stability import critical_velocity

    B0, C0, v0, P, chi, mu = (x[..., i] for i in range(6))
    r = critical_velocity(plow_mass, B0, C0, v0, chi, mu, P / (mu * GRAVITY * chi), domain=domain)
    val = r["v_c"] if name == "v_c" else r["k_star"]
    return np.where(r["status"] == "inside", val, np.nan), r


def target_value(name, values, plow_mass=None, domain=None):
    """Value of a target at the constants (v_c [m s-1] and k_star [m-1] at `plow_mass` [kg])."""
    x = _theta(values)
    if name in BASIS:
        return float(x[BASIS.index(name)])
    return float(_stability_target(name, x, plow_mass, domain)[0])


def target_gradient(name, values, plow_mass=None, domain=None, rel_step=1e-6):
    """Gradient of a target with respect to :data:`BASIS` (the delta method's g).

    Parameters
    ----------
    name : str
        One of :data:`TARGETS` (or a :data:`BASIS` name).
    values : dict
        The constants. [their units]
    plow_mass : float, optional
        Plow mass for v_c and k_star. [kg]
    domain : washfit.model.stability.Domain or dict, optional
        Validity domain of v_c (default 0.2-2 m/s, 10-125 m-1).
    rel_step : float
        Relative step of the central differences. [1]

    Returns
    -------
    value : float
        The target. [its unit]
    gradient : numpy.ndarray, shape (6,)
        ∂target/∂θ. [its unit per the basis' units]

    Raises
    ------
    DesignError
        On an unknown target, a missing plow mass, or v_c not inside the domain (at the domain's
        edge or above it the linearised variance means nothing) or k* pinned at an end of the
        k range (no spread).
    """
    x = _theta(values)
    if name in BASIS:
        g = np.zeros(6)
        g[BASIS.index(name)] = 1.0
        return float(x[BASIS.index(name)]), g
    if name not in TARGETS:
        raise DesignError(f"target must be one of {TARGETS}, got {name!r}")
    if plow_mass is None or not plow_mass > 0:
        raise DesignError(f"target {name} needs a plow mass > 0 (--plow-mass), got {plow_mass!r}")
    h = rel_step * np.abs(x)
    X = np.repeat(x[None, :], 13, axis=0)
    for i in range(6):
        X[1 + 2 * i, i] += h[i]
        X[2 + 2 * i, i] -= h[i]
    f, r = _stability_target(name, X, plow_mass, domain)
    st = r["status"][0]
    if st != "inside":
        raise DesignError(
            f"target {name} at m = {plow_mass} kg: v_c is not inside the validity "
            f"domain (status {st!r}); its variance cannot be linearised"
        )
    if name == "k_star" and bool(r["k_star_on_edge"][0]):
        raise DesignError(
            f"target k_star at m = {plow_mass} kg is pinned at an end of the "
            "domain's k range: it has no spread to shrink"
        )
    if not np.all(np.isfinite(f)):
        raise DesignError(
            f"target {name} at m = {plow_mass} kg leaves the domain within a "
            f"relative step {rel_step} of the constants"
        )
    g = np.array([(f[1 + 2 * i] - f[2 + 2 * i]) / (2 * h[i]) for i in range(6)])
    return float(f[0]), g


# ----------------------------------------------------------------------------- criteria
def _scale(F0, infos):
    """Unit-free scaling of the basis (the square root of the mean diagonal information)."""
    d = np.diag(F0) + np.mean(np.diagonal(infos, axis1=1, axis2=2), axis=0)
    return np.sqrt(np.where(d > 0, d, 1.0))


def criterion(F, G=None, kind="c"):
    """Design criterion of information matrices (smaller is better).

    Parameters
    ----------
    F : numpy.ndarray, shape (..., p, p)
        Information matrices.
    G : numpy.ndarray, shape (p, t), optional
        Weighted gradients of the targets (c-criterion: trace Gᵀ F⁻¹ G). [target / basis units]
    kind : {"c", "D"}
        ``c``: the targets' summed variance; ``D``: −log det F.

    Returns
    -------
    numpy.ndarray, shape (...)
        The criterion; inf where F is singular.
    """
    if kind == "D":
        sign, logdet = np.linalg.slogdet(F)
        return np.where(sign > 0, -logdet, np.inf)
    if G is None:
        raise DesignError("the c-criterion needs the targets' gradients")
    Gb = np.broadcast_to(G, F.shape[:-2] + G.shape)
    try:
        X = np.linalg.solve(F, Gb)
    except np.linalg.LinAlgError:
        # Some matrix of the stack is singular: do them one by one.
        flat_F = F.reshape((-1,) + F.shape[-2:])
        out = np.empty(flat_F.shape[0])
        for i, f in enumerate(flat_F):
            try:
                out[i] = np.sum(G * np.linalg.solve(f, G))
            except np.linalg.LinAlgError:
                out[i] = np.inf
        return out.reshape(F.shape[:-2])
    val = np.sum(Gb * X, axis=(-2, -1))
    return np.where(val > 0, val, np.inf)


def choose_runs(
    F0, infos, n_runs, G=None, kind="c", max_repeats=None, exchange=True, max_passes=10
):
    """The n_runs candidates (repeats allowed) minimising the criterion of F0 + Σ I.

    Greedy: each run in turn is the candidate that lowers the criterion most; then a Fedorov
    exchange: each chosen run is replaced by the best candidate while that lowers the criterion,
    until a whole pass changes nothing.

    Parameters
    ----------
    F0 : numpy.ndarray, shape (p, p)
        Information already in hand (the campaign's).
    infos : numpy.ndarray, shape (n, p, p)
        Information of each candidate.
    n_runs : int
        Runs to choose. [1]
    G : numpy.ndarray, shape (p, t), optional
        Weighted target gradients (c-criterion).
    kind : {"c", "D"}
        Criterion (:func:`criterion`).
    max_repeats : int, optional
        Most times one candidate may be chosen (None: no limit).
    exchange : bool
        Run the exchange passes after the greedy choice.
    max_passes : int
        Most exchange passes. [1]

    Returns
    -------
    numpy.ndarray of int
        Indices into `infos`, in the order chosen.

    Raises
    ------
    DesignError
        When n_runs < 1, or no candidate makes the criterion finite.
    """
    if n_runs < 1:
        raise DesignError(f"runs: need at least 1, got {n_runs}")
    s = _scale(F0, infos)
    S = 1.0 / np.outer(s, s)
    F0s, Is = F0 * S, infos * S
    Gs = None if G is None else G / s[:, None]
    # A whisper of prior keeps the first steps of a campaign that determines nothing finite.
    F = F0s + 1e-10 * np.eye(F0.shape[0])
    count = np.zeros(len(infos), int)
    chosen = []
    for _ in range(n_runs):
        crit = criterion(F + Is, Gs, kind)
        if max_repeats is not None:
            crit = np.where(count >= max_repeats, np.inf, crit)
        i = int(np.argmin(crit))
        if not np.isfinite(crit[i]):
            raise DesignError(
                "no candidate run makes the target's variance finite: the design "
                "cannot determine it"
            )
        chosen.append(i)
        count[i] += 1
        F = F + Is[i]
    if exchange:
        best = float(criterion(F, Gs, kind))
        for _ in range(max_passes):
            changed = False
            for p in range(n_runs):
                Fm = F - Is[chosen[p]]
                crit = criterion(Fm + Is, Gs, kind)
                if max_repeats is not None:
                    crit = np.where(
                        (count >= max_repeats) & (np.arange(len(infos)) != chosen[p]), np.inf, crit
                    )
                i = int(np.argmin(crit))
                if crit[i] < best * (1 - 1e-9):
                    count[chosen[p]] -= 1
                    count[i] += 1
                    chosen[p] = i
                    F = Fm + Is[i]
                    best = float(crit[i])
                    changed = True
            if not changed:
                break
    return np.asarray(chosen, int)


def order_by_gain(F0, infos, G=None, kind="c"):
    """Order runs so that each next one buys the most (greedy among the runs themselves).

    Parameters
    ----------
    F0 : numpy.ndarray, shape (p, p)
        Information in hand.
    infos : numpy.ndarray, shape (n, p, p)
        The runs' information.
    G : numpy.ndarray, shape (p, t), optional
        Weighted target gradients.
    kind : {"c", "D"}
        Criterion.

    Returns
    -------
    numpy.ndarray of int
        The order (a permutation of range(n)).
    """
    left = list(range(len(infos)))
    F = F0 + 1e-10 * np.diag(np.diag(F0) + 1.0)
    order = []
    while left:
        crit = criterion(F + infos[left], G, kind)
        j = left.pop(int(np.argmin(crit)))
        order.append(j)
        F = F + infos[j]
    return np.asarray(order, int)


def _solve(F, g):
    """u = F⁻¹ g on the parameters g depends on, or None when F does not determine g.

    Parameters with no information at all (a campaign without χ or μ measurements) are left
    out when the target does not depend on them; the rank of the rest is judged on the
    unit-scaled matrix, as ``fisher.crb`` does.
    """
    d = np.diag(F)
    need = (d > 0) | (g != 0)
    if np.any((g != 0) & ~(d > 0)):
        return None
    idx = np.flatnonzero(need)
    Fs = F[np.ix_(idx, idx)]
    s = np.sqrt(np.diag(Fs))
    A = Fs / np.outer(s, s)
    w = np.linalg.eigvalsh(0.5 * (A + A.T))
    if not w[0] > 1e-12 * w[-1]:
        return None
    u = np.zeros_like(g, dtype=float)
    u[idx] = np.linalg.solve(A, g[idx] / s) / s
    return u


def predicted_stderr(F, g):
    """Cramér–Rao stderr sqrt(gᵀ F⁻¹ g) of a target (inf when F cannot determine it).

    Parameters
    ----------
    F : numpy.ndarray, shape (p, p)
        Information matrix.
    g : numpy.ndarray, shape (p,)
        The target's gradient.

    Returns
    -------
    float
        Predicted 1σ. [the target's unit]
    """
    u = _solve(F, np.asarray(g, float))
    if u is None:
        return math.inf
    v = float(g @ u)
    return math.sqrt(v) if v > 0 and math.isfinite(v) else math.inf


def information_shares(per_run, F, g):
    """Share of a target's information carried by each run: gᵀF⁻¹ I_i F⁻¹g / gᵀF⁻¹g.

    The shares are non-negative and sum to 1 over the runs that make up F (Σ I_i = F).

    Parameters
    ----------
    per_run : numpy.ndarray, shape (n, p, p)
        Each run's information.
    F : numpy.ndarray, shape (p, p)
        Their sum (the campaign's information).
    g : numpy.ndarray, shape (p,)
        The target's gradient.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Shares. [1]

    Raises
    ------
    DesignError
        When F does not determine the target (the shares are then undefined).
    """
    u = _solve(F, np.asarray(g, float))
    if u is None:
        raise DesignError("the campaign's information does not determine this target")
    q = np.einsum("i,nij,j->n", u, per_run, u)
    return q / float(g @ u)


# ----------------------------------------------------------------------------- the whole design
def parse_targets(spec):
    """Targets and weights from ``"v_c"``, ``"v_c,v0"`` or ``"v_c:2,v0:1"`` (or a dict).

    Parameters
    ----------
    spec : str or dict
        Target names, optionally with weights (relative variances are summed with them).

    Returns
    -------
    dict
        name -> weight. [1]

    Raises
    ------
    DesignError
        On an unknown name or a weight that is not a positive number.
    """
    if isinstance(spec, dict):
        items = list(spec.items())
    else:
        items = []
        for part in str(spec).split(","):
            name, _, w = part.strip().partition(":")
            try:
                items.append((name.strip(), float(w) if w else 1.0))
            except ValueError:
                raise DesignError(f"target weight {w!r} of {name!r} is not a number") from None
    out = {}
    for name, w in items:
        if name not in TARGETS:
            raise DesignError(
                f"target must be one of {TARGETS} (or a weighted set like "
                f"'v_c:2,v0:1'), got {name!r}"
            )
        if not (math.isfinite(w) and w > 0):
            raise DesignError(f"target weight of {name}: must be > 0, got {w!r}")
        out[name] = out.get(name, 0.0) + w
    if not out:
        raise DesignError("no target given")
    return out


def plan(
    F0,
    candidates,
    infos,
    values,
    targets,
    n_runs,
    plow_mass=None,
    domain=None,
    kind="c",
    max_repeats=None,
    allowed=None,
    tests=None,
):
    """Choose the next runs and say what each buys.

    Parameters
    ----------
    F0 : numpy.ndarray, shape (6, 6)
        The campaign's information (:func:`campaign_information`).
    candidates : pandas.DataFrame
        Feasible runs (:func:`candidate_grid`).
    infos : numpy.ndarray, shape (n, 6, 6)
        Their information (:func:`run_information`).
    values : dict
        The campaign's constants. [their units]
    targets : str or dict
        Target(s) (:func:`parse_targets`); a set minimises the weighted sum of relative variances.
    n_runs : int
        Runs to add. [1]
    plow_mass : float, optional
        Plow mass of v_c and k_star. [kg]
    domain : washfit.model.stability.Domain or dict, optional
        Validity domain of v_c.
    kind : {"c", "D"}
        c-optimal for the targets, or D-optimal (log det F, every constant at once).
    max_repeats : int, optional
        Most times one candidate may be chosen.
    allowed : array_like of bool, optional
        Candidates the criterion may choose (default all): those inside the region the laws
        were fitted on (:mod:`washfit.design.evidence`).
    tests : array_like of int, optional
        Candidates taken as given, whatever the criterion (test runs; repeats allowed): the
        other ``n_runs - len(tests)`` are chosen without counting their information, and come
        after those in the order.

    Returns
    -------
    dict
        ``runs`` (the chosen candidates in the order that buys most first, then the test runs,
        with ``role`` (precision, test) and columns ``<target>_stderr_after`` after adding that
        run and those before it), ``targets`` ({name: {"value", "weight", "stderr_now",
        "stderr_after", "stderr_after_precision", "unit"}}: after all the runs, and after the
        chosen ones only), ``indices`` (into `candidates`), ``F_after``.

    Raises
    ------
    DesignError
        When a target cannot be linearised or determined (see :func:`target_gradient`), or
        more test runs than runs are given.
    """
    tw = parse_targets(targets)
    grads, tinfo = {}, {}
    for name, w in tw.items():
        val, g = target_gradient(name, values, plow_mass, domain)
        grads[name] = g
        tinfo[name] = {
            "value": val,
            "weight": w,
            "unit": _UNITS[name],
            "stderr_now": predicted_stderr(F0, g),
        }
    G = np.column_stack(
        [math.sqrt(w) * grads[n] / max(abs(tinfo[n]["value"]), 1e-300) for n, w in tw.items()]
    )
    if n_runs < 1:
        raise DesignError(f"runs: need at least 1, got {n_runs}")
    tests = np.zeros(0, int) if tests is None else np.asarray(tests, int).ravel()
    n_chosen = n_runs - tests.size
    if n_chosen < 0:
        raise DesignError(f"{tests.size} test runs: more than the {n_runs} runs asked")
    pool = np.arange(len(infos)) if allowed is None else np.flatnonzero(np.asarray(allowed, bool))
    idx = np.zeros(0, int)
    if n_chosen:
        if not pool.size:
            raise DesignError("no candidate may be chosen (none is allowed)")
        sub = choose_runs(F0, infos[pool], n_chosen, G=G, kind=kind, max_repeats=max_repeats)
        idx = pool[sub][order_by_gain(F0, infos[pool[sub]], G, kind)]
    idx = np.concatenate([idx, tests]).astype(int)
    runs = candidates.iloc[idx].reset_index(drop=True)
    runs["role"] = ["precision"] * n_chosen + ["test"] * tests.size
    F = F0.copy()
    after = {n: [] for n in tw}
    for i in idx:
        F = F + infos[i]
        for n in tw:
            after[n].append(predicted_stderr(F, grads[n]))
    for n in tw:
        runs[f"{n}_stderr_after"] = after[n]
        tinfo[n]["stderr_after"] = after[n][-1]
        tinfo[n]["stderr_after_precision"] = (
            after[n][n_chosen - 1] if n_chosen else tinfo[n]["stderr_now"]
        )
    return {"runs": runs, "targets": tinfo, "indices": idx, "F_after": F, "gradients": grads}


_UNITS = {"B0": "kg m-1 s-1", "C0": "m2 kg-1", "v0": "m s-1", "v_c": "m s-1", "k_star": "m-1"}
