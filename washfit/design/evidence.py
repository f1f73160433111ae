"""A design within the evidence: where the next runs may go, and where the target is decided.

The c-optimal choice of :mod:`washfit.design.optimal` trusts the laws wherever a candidate
lies: left to itself it sends runs to the (v, ⟨M⟩, ω) where the model says a run carries most
information on the target, often far from any run the laws were fitted on. This module keeps a
design within the evidence:

- **the region**: the runs the campaign's laws were fitted on (:func:`washfit.laws.region.
  region_of_fit`: the hull of their (ln v, ln ω), the interval of their ⟨M⟩), or, for a
  campaign without fitted runs, the paper's design as :func:`washfit.design.fisher.paper_design`
  reconstructs it (:func:`design_region`);
- **the extension** a user asks for (:func:`parse_extend`): a factor per dimension by which a
  candidate may lie beyond the fitted runs (above the highest or below the lowest value there;
  for ω at the candidate's velocity); without one, the runs that shrink the target's error are
  chosen among candidates inside the region only;
- **the onset** (:func:`onset`): where v_c is decided, v = v_c, ⟨M⟩ = m/μ, ω = k* v_c for a plow of
  mass m; the test runs (:func:`onset_candidates`) stand there and beside it (ω × 1.25^±1 at v_c,
  v_c × 1.1^±1 at k*), whether or not the region reaches it: they measure H where the
  target is decided, and the design gives the H the laws predict there (with the model's and
  the run's error, :func:`predicted_response`) so that the measurement tests the laws. The
  error the design promises is that of the runs chosen inside the region; the test runs'
  information is counted only in a second figure, the error if the laws hold at the onset;
- **each proposed run's validity** (:func:`annotate_runs`): laws.region's record (inside, and
  per dimension the side and factor), and whether it lies within the allowed region.

:func:`propose` puts it together for ``washfit design``, the report's design section and the
validation study (``python -m benchmarks.design``). Pure: numpy and pandas in, out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from washfit.design import optimal as d
from washfit.laws import region as lr
from washfit.model.models import G_law, H_law, H_law_jacobian

__all__ = [
    "CANDIDATE_RATIOS",
    "DIMENSIONS",
    "MIN_AMPLITUDE_SCALE",
    "ONSET_STENCIL",
    "DesignRegion",
    "amplitude_scale",
    "annotate_runs",
    "default_test_runs",
    "design_region",
    "onset",
    "onset_candidates",
    "paper_region",
    "parse_extend",
    "predicted_response",
    "propose",
    "reach",
    "reach_words",
    "verdict_words",
]

#: The region's dimensions, as laws.region names them.
DIMENSIONS = tuple(k for k, _, _ in lr.DIMENSIONS)
#: Names a user may give a dimension in ``--extend`` (case-sensitive), and its key.
_ALIASES = {
    "v": "velocity",
    "velocity": "velocity",
    "omega": "omega",
    "w": "omega",
    "M": "plowed_mass",
    "<M>": "plowed_mass",
    "plowed_mass": "plowed_mass",
}
#: Symbols of the dimensions in words.
_SYMBOL = {"velocity": "v", "omega": "omega", "plowed_mass": "<M>"}
#: Wanted ω/ω_c of the candidates at each (v, ⟨M⟩), before the region keeps those inside:
#: 21 log-spaced over 1/4 .. 8 (ω*/ω_c reaches beyond 4 for the masses of interest). [1]
CANDIDATE_RATIOS = tuple(np.geomspace(0.25, 8.0, 21).tolist())
#: Lowest fraction of the stage amplitude a run is lowered to, to keep its lift within the
#: force sensors' range. [1]
MIN_AMPLITUDE_SCALE = 0.2
#: The test runs' points around the onset, in the order they are taken: (v / v_c, k / k*, name).
ONSET_STENCIL = (
    (1.0, 1.0, "onset"),
    (1.0, 1 / 1.25, "onset, k*/1.25"),
    (1.0, 1.25, "onset, 1.25 k*"),
    (1 / 1.1, 1.0, "onset, v_c/1.1"),
    (1.1, 1.0, "onset, 1.1 v_c"),
)


def parse_extend(spec=None):
    """The factors by which a design may reach beyond the fitted runs, per dimension.

    Parameters
    ----------
    spec : None, float, str, dict or sequence of str
        None, "" or "none": no extension (every factor 1); a number or "2": that factor in every
        dimension; "omega=2.2", "v=1.2,omega=2" or a sequence of such items: per dimension (v,
        omega, M; the others stay 1); "inf" is no limit; a dict dimension -> factor.

    Returns
    -------
    dict
        velocity, omega, plowed_mass -> factor >= 1. [1]

    Raises
    ------
    washfit.design.optimal.DesignError
        On an unknown dimension or a factor that is not a number >= 1.
    """
    out = dict.fromkeys(DIMENSIONS, 1.0)
    if spec is None:
        return out
    if isinstance(spec, dict):
        items = list(spec.items())
    else:
        parts = [spec] if isinstance(spec, (str, int, float)) else list(spec)
        items = []
        for p in parts:
            for item in str(p).split(","):
                item = item.strip()
                if not item or item.lower() == "none":
                    continue
                key, eq, val = item.partition("=")
                items.append((key.strip(), val) if eq else (None, key))
    for key, val in items:
        try:
            f = float(val)
        except (TypeError, ValueError):
            raise d.DesignError(f"--extend {val!r}: a factor must be a number >= 1") from None
        if not f >= 1:
            raise d.DesignError(f"--extend {val!r}: a factor must be >= 1 (1: no extension)")
        if key is None:
            out = dict.fromkeys(DIMENSIONS, f)
            continue
        if key not in _ALIASES:
            raise d.DesignError(f"--extend {key}={val}: the dimensions are v, omega and M")
        out[_ALIASES[key]] = f
    return out


def paper_region():
    """The paper's region: the imposed_flat runs of :func:`washfit.design.fisher.paper_design`.

    Returns
    -------
    washfit.laws.region.FittedRegion
    """
    from washfit.design.fisher import paper_design

    rows = paper_design()
    rows = rows[rows["scene"] == "imposed_flat"]
    return lr.fitted_region(rows, rows["scene"])


@dataclass(frozen=True)
class DesignRegion:
    """The region a design's runs may be chosen in.

    Attributes
    ----------
    region : washfit.laws.region.FittedRegion
        The fitted runs' region.
    source : str
        ``campaign`` (this campaign's fitted runs) or ``paper`` (the paper's design).
    extend : dict
        Per dimension the factor the user allows beyond the fitted runs. [1]
    """

    region: lr.FittedRegion
    source: str = "campaign"
    extend: dict = field(default_factory=lambda: dict.fromkeys(DIMENSIONS, 1.0))

    @property
    def extrapolates(self):
        """Whether the user let the design reach beyond the fitted runs."""
        return any(f > 1 for f in self.extend.values())

    def validity(self, velocity, omega, plowed_mass):
        """laws.region's validity record of a run (without its ``omega_star`` key)."""
        rec = lr.validity(self.region, velocity, omega, plowed_mass)
        rec.pop("omega_star", None)
        return rec

    def allows(self, record):
        """Whether a validity record lies within the region extended by :attr:`extend`."""
        for key in DIMENSIONS:
            dim = record.get(key)
            if not isinstance(dim, dict) or dim["side"] == "inside":
                continue
            f, e = dim["factor"], self.extend[key]
            if not (1 / e * (1 - lr.RTOL) <= f <= e * (1 + lr.RTOL)):
                return False
        return record.get("inside_campaign") is not None

    def describe(self):
        """The region in words: whose runs, their ranges, and the extension."""
        r = self.region
        whose = (
            f"the {r.n_runs} {'/'.join(r.scenes)} runs the laws were fitted on"
            if self.source == "campaign"
            else "the paper's design (washfit.design.fisher.paper_design; the campaign has no "
            "fitted runs of its own)"
        )
        text = (
            f"{whose}: v {r.velocity[0]:.3g}-{r.velocity[1]:.3g} m/s, <M> "
            f"{r.plowed_mass[0]:.3g}-{r.plowed_mass[1]:.3g} kg, omega within the hull of their "
            f"(ln v, ln omega) ({r.omega[0]:.3g}-{r.omega[1]:.3g} rad/s overall)"
        )
        if self.extrapolates:
            ext = ", ".join(
                f"{_SYMBOL[k]} {'without limit' if math.isinf(f) else f'{f:g}x'}"
                for k, f in self.extend.items()
                if f > 1
            )
            text += f"; extended on request by {ext} beyond them"
        return text

    def to_dict(self):
        """JSON-ready: source, fitted_region, extend, extrapolates."""
        return {
            "source": self.source,
            "fitted_region": self.region.to_dict(),
            "extend": {k: (None if math.isinf(f) else f) for k, f in self.extend.items()},
            "extrapolates": self.extrapolates,
            "description": self.describe(),
        }


def design_region(runs, constants, extend=None):
    """The region of a campaign's design: its fitted runs (else the paper's), extended.

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv's rows.
    constants : washfit.records.results.Constants or dict
        constants.json (``method.G_runs_in_fit`` says which scenes entered the fit).
    extend : see :func:`parse_extend`

    Returns
    -------
    DesignRegion
    """
    fitted = lr.region_of_fit(runs, constants)
    ext = parse_extend(extend)
    if fitted is None:
        return DesignRegion(paper_region(), "paper", ext)
    return DesignRegion(fitted, "campaign", ext)


def onset(values, plow_mass, domain=None):
    """Where v_c of a plow of mass m is decided: v_c, k*, ω* = k* v_c, ⟨M⟩ = m / μ.

    Parameters
    ----------
    values : dict
        The constants. [their units]
    plow_mass : float
        Plow mass m. [kg]
    domain : washfit.model.stability.Domain or dict, optional
        Validity domain of v_c.

    Returns
    -------
    dict or None
        plow_mass [kg], v_c [m s-1], k_star [m-1], omega_star [rad s-1], plowed_mass [kg];
        None when v_c is not inside the domain.
    """
    v = d.target_value("v_c", values, plow_mass, domain)
    k = d.target_value("k_star", values, plow_mass, domain)
    if not (math.isfinite(v) and math.isfinite(k)):
        return None
    return {
        "plow_mass": float(plow_mass),
        "v_c": v,
        "k_star": k,
        "omega_star": k * v,
        "plowed_mass": float(plow_mass) / float(values["mu"]),
    }


def onset_candidates(point, C0, v0, n=None, **grid):
    """The test runs' candidates at and beside the onset (:data:`ONSET_STENCIL`).

    Velocities are rounded to 0.01 m/s and ⟨M⟩ to 0.01 kg (what an operator sets); each
    excitation is snapped as :func:`washfit.design.optimal.candidate_grid` snaps any.

    Parameters
    ----------
    point : dict
        :func:`onset`.
    C0, v0 : float
        The campaign's constants (for ω_c). [m2 kg-1], [m s-1]
    n : int, optional
        Stencil points to use (the first n; default all). [1]
    **grid
        Passed to :func:`washfit.design.optimal.candidate_grid` (scene, track_length, ...).

    Returns
    -------
    pandas.DataFrame
        candidate_grid's columns and ``test_point`` (its name in words); the points that are
        not feasible (outside omega_range, too long a record, near Nyquist) left out.
    """
    from washfit.model.models import omega_c_law

    rows = []
    M = round(point["plowed_mass"], 2)
    for fv, fk, name in ONSET_STENCIL[: len(ONSET_STENCIL) if n is None else n]:
        v = round(point["v_c"] * fv, 2)
        ratio = point["k_star"] * fk * v / float(omega_c_law(v, M, C0, v0))
        try:
            c = d.candidate_grid([v], [M], C0, v0, omega_ratios=[ratio], **grid)
        except d.DesignError:
            continue
        rows.append(c.assign(test_point=name))
    if not rows:
        return pd.DataFrame(columns=["test_point"])
    return pd.concat(rows, ignore_index=True)


def amplitude_scale(
    candidates, values, rel_noise, limit, amplitude=0.002, sample_rate=100.0, lowest=0.2, margin=0.9
):
    """The fraction of the stage amplitude each candidate is run at: 1, or less where the lift
    would reach the force sensors' range.

    The lift's swing and its granular noise scale with the amplitude (the noise as the
    campaign's runs measured it, relative to the response: a run at a lower amplitude keeps
    its stderr over |H|); the mean lift and the track's force do not. A run whose expected
    largest lift (:func:`washfit.design.optimal.force_peak`) passes the limit is given the
    amplitude that brings it to `margin` of the limit, if that is at least `lowest` of it.

    Parameters
    ----------
    candidates : pandas.DataFrame
        As :func:`washfit.design.optimal.force_peak` takes them.
    values : dict
        The constants. [their units]
    rel_noise : float
        Per-component stderr over |H|. [1]
    limit : float
        Largest lift the sensors record. [N]
    amplitude : float
        The stage amplitude asked. [m]
    sample_rate : float
        DAQ rate. [Hz]
    lowest : float
        Lowest fraction allowed. [1]
    margin : float
        Fraction of the limit a lowered run's largest lift is brought to. [1]

    Returns
    -------
    numpy.ndarray
        Fraction of `amplitude` per candidate (NaN: infeasible even at `lowest`). [1]
    """
    full = d.force_peak(candidates, values, rel_noise, amplitude=amplitude, sample_rate=sample_rate)
    base = d.force_peak(candidates, values, rel_noise, amplitude=0.0, sample_rate=sample_rate)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(full < limit, 1.0, (margin * limit - base) / (full - base))
    return np.where(f >= lowest, f, np.nan)


def default_test_runs(n_runs, has_onset):
    """Test runs of a design of `n_runs`: a quarter of them when the target has an onset."""
    return n_runs // 4 if has_onset else 0


def predicted_response(runs, values, F0):
    """The H (or G) the laws predict at each run, with the model's 1σ from the campaign.

    Parameters
    ----------
    runs : pandas.DataFrame
        scene, velocity [m s-1], plowed_mass [kg], omega [rad s-1].
    values : dict
        The constants. [their units]
    F0 : numpy.ndarray, shape (6, 6)
        The campaign's information (its inverse is the constants' covariance).

    Returns
    -------
    pandas.DataFrame
        ``pred_re``, ``pred_im`` [N m-1] and ``pred_stderr_re``, ``pred_stderr_im`` (the model's
        1σ, from the constants' Cramér–Rao covariance) [N m-1], one row per run.
    """
    x = d._theta(values)
    w, v, M = (runs[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
    is_g, _ = d._kinds(runs["scene"].to_numpy())
    resp = np.where(is_g, G_law(w, v, M, x[4], *x[:4]), H_law(w, v, M, *x[:4]))
    n = w.size
    J = H_law_jacobian(w, v, M, *x[:4], is_g=is_g, chi=x[4])
    s = np.sqrt(np.where(np.diag(F0) > 0, np.diag(F0), 1.0))
    cov = (np.linalg.pinv(F0 / np.outer(s, s)) / np.outer(s, s))[:4, :4]
    var = np.einsum("ij,jk,ik->i", J, cov, J)
    sd = np.sqrt(np.clip(var, 0, None))
    return pd.DataFrame(
        {
            "pred_re": np.real(resp),
            "pred_im": np.imag(resp),
            "pred_stderr_re": sd[:n],
            "pred_stderr_im": sd[n:],
        },
        index=runs.index,
    )


def annotate_runs(runs, dregion):
    """Each run's validity against the fitted region, as columns and records.

    Parameters
    ----------
    runs : pandas.DataFrame
        velocity [m s-1], omega [rad s-1], plowed_mass [kg].
    dregion : DesignRegion
        The design's region.

    Returns
    -------
    table : pandas.DataFrame
        `runs` with ``inside_fitted`` (bool), ``within_design_region`` (bool: inside the region
        extended as asked), ``region_verdict`` ("inside" or each dimension outside with its
        factor) and per dimension ``<dim>_side`` (inside, above, below) and ``<dim>_factor``
        (the value over the end of the fitted range it passes; 1 inside). [1]
    records : list of dict
        laws.region's validity record of each run.
    """
    out = runs.copy()
    recs = [
        dregion.validity(r.velocity, r.omega, r.plowed_mass)
        for r in runs[["velocity", "omega", "plowed_mass"]].itertuples()
    ]
    out["inside_fitted"] = [bool(r["inside_campaign"]) for r in recs]
    out["within_design_region"] = [dregion.allows(r) for r in recs]
    out["region_verdict"] = [lr.short_verdict(r) for r in recs]
    for key in DIMENSIONS:
        out[f"{key}_side"] = [r[key]["side"] for r in recs]
        out[f"{key}_factor"] = [r[key]["factor"] for r in recs]
    return out, recs


def verdict_words(record):
    """A validity record in words: "inside the fitted runs" or "outside the fitted runs
    (omega 2.1x)"; "" when undetermined."""
    v = lr.short_verdict(record)
    if v in ("", "inside"):
        return v and "inside the fitted runs"
    return f"outside the fitted runs ({v})"


def reach(table):
    """How far a set of runs reaches beyond the fitted ones, per dimension.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`annotate_runs`' table.

    Returns
    -------
    dict
        ``n_outside`` [1] and per dimension ``above`` (largest factor above, or None) and
        ``below`` (smallest factor below, or None). [1]
    """
    out = {"n_outside": int((~table["inside_fitted"].astype(bool)).sum())}
    for key in DIMENSIONS:
        side, f = table[f"{key}_side"], table[f"{key}_factor"].astype(float)
        up, down = f[side == "above"], f[side == "below"]
        out[key] = {
            "above": float(up.max()) if len(up) else None,
            "below": float(down.min()) if len(down) else None,
        }
    return out


def reach_words(r):
    """:func:`reach` in words: "omega up to 2.1x above" or "" when every run is inside."""
    parts = []
    for key in DIMENSIONS:
        for side in ("above", "below"):
            f = r[key][side]
            if f is not None:
                parts.append(f"{_SYMBOL[key]} {lr.format_factor(f)} ({side})")
    return ", ".join(parts)


def propose(
    F0,
    values,
    targets,
    n_runs,
    dregion,
    noise,
    *,
    velocities,
    masses,
    onset_grid=True,
    plow_mass=None,
    domain=None,
    n_test=None,
    scene="imposed_flat",
    omega_range=None,
    kind="c",
    max_repeats=None,
    spreads=None,
    duration_exponent=0.0,
    reference_duration=None,
    track_length=5.0,
    sample_rate=100.0,
    max_duration=300.0,
    min_duration=30.0,
    amplitude=0.002,
    min_amplitude_scale=MIN_AMPLITUDE_SCALE,
    lift_limit=None,
):
    """A design within the evidence: runs that shrink the target's error inside the region, and
    runs that test the laws at the onset.

    Parameters
    ----------
    F0 : numpy.ndarray, shape (6, 6)
        The campaign's information.
    values : dict
        The constants. [their units]
    targets : str or dict
        Target(s) (:func:`washfit.design.optimal.parse_targets`).
    n_runs : int
        Runs to add, the test runs among them. [1]
    dregion : DesignRegion
        Where the runs that shrink the error may be chosen.
    noise : dict
        ``rel_noise`` [1], ``chi_stderr`` and ``mu_stderr`` [1] (None: no information).
    velocities, masses : sequence of float
        The rig's velocities and plowed masses. [m s-1], [kg]
    onset_grid : bool
        Add the onset's v_c and m/μ to them (when the target has an onset).
    plow_mass : float, optional
        Plow mass of v_c and k_star. [kg]
    domain : washfit.model.stability.Domain or dict, optional
        Validity domain of v_c.
    n_test : int, optional
        Test runs at the onset (default :func:`default_test_runs`); 0 for none.
    scene, omega_range, track_length, sample_rate, max_duration, min_duration
        As :func:`washfit.design.optimal.candidate_grid`.
    kind, max_repeats
        As :func:`washfit.design.optimal.plan`.
    spreads, duration_exponent, reference_duration
        As :func:`washfit.design.optimal.run_information`.
    amplitude : float
        Stage amplitude (the lift's swing, :func:`washfit.design.optimal.force_peak`). [m]
    min_amplitude_scale : float
        Lowest fraction of `amplitude` a run may be given to keep its lift within the sensors'
        range (:func:`amplitude_scale`). [1]
    lift_limit : float, optional
        Largest lift the sensors record (default :func:`washfit.design.optimal.lift_limit`). [N]

    Returns
    -------
    dict
        :func:`washfit.design.optimal.plan`'s result, its ``runs`` with the columns of
        :func:`annotate_runs` and :func:`predicted_response`, ``role`` (precision, test) and
        ``test_point``; and ``records`` (each run's validity record), ``onset``
        (:func:`onset` or None), ``region`` (`dregion`), ``reach`` (:func:`reach`),
        ``candidates`` (all of them, annotated), ``n_test`` and ``notes`` (lines in words).

    Raises
    ------
    washfit.design.optimal.DesignError
        When no candidate is feasible, none lies in the region, test runs are asked without a
        target that has an onset, or a target cannot be linearised.
    """
    if n_runs < 1:
        raise d.DesignError(f"runs: need at least 1, got {n_runs}")
    tw = d.parse_targets(targets)
    has_onset = any(t in ("v_c", "k_star") for t in tw) and plow_mass is not None
    point = onset(values, plow_mass, domain) if has_onset else None
    if n_test is None:
        n_test = default_test_runs(n_runs, point is not None)
    if n_test and point is None:
        raise d.DesignError(
            "test runs stand at the onset of v_c (v = v_c, <M> = m/mu, omega = k* v_c): "
            "they need a target v_c or k_star with --plow-mass"
        )
    if not 0 <= n_test <= n_runs:
        raise d.DesignError(f"test runs: need 0 to {n_runs} (the runs asked), got {n_test}")
    vs, ms = {float(v) for v in velocities}, {float(m) for m in masses}
    if point is not None and onset_grid:
        vs.add(round(point["v_c"], 2))
        ms.add(round(point["plowed_mass"], 2))
    grid = {
        "scene": scene,
        "omega_range": omega_range,
        "track_length": track_length,
        "sample_rate": sample_rate,
        "max_duration": max_duration,
        "min_duration": min_duration,
    }
    cand = d.candidate_grid(
        sorted(vs), sorted(ms), values["C0"], values["v0"], omega_ratios=CANDIDATE_RATIOS, **grid
    ).assign(role="precision", test_point="")
    if point is not None:
        tests = onset_candidates(point, values["C0"], values["v0"], **grid)
        if len(tests):
            cand = pd.concat([cand, tests.assign(role="test")], ignore_index=True)
    limit = d.lift_limit() if lift_limit is None else lift_limit
    cand = cand.assign(
        amplitude_scale=amplitude_scale(
            cand, values, noise["rel_noise"], limit, amplitude, sample_rate, min_amplitude_scale
        )
    )
    cand = cand[np.isfinite(cand["amplitude_scale"])].reset_index(drop=True)
    if not len(cand):
        raise d.DesignError(
            "no feasible run: every candidate's lift would reach the force sensors' range "
            f"even at {min_amplitude_scale:g} of the amplitude (lower --amplitude or the masses)"
        )
    cand, _ = annotate_runs(cand, dregion)
    notes = []
    test_rows = np.flatnonzero(cand["role"].to_numpy() == "test")
    if n_test and not test_rows.size:
        notes.append(
            "no test run: no point at the onset is feasible (the lift reaches the sensors' "
            "range, or the record is too long or too near Nyquist)"
        )
        n_test = 0
    tests_idx = np.resize(test_rows, n_test) if n_test else None
    allowed = (cand["role"] == "precision") & cand["within_design_region"]
    if n_runs - n_test and not allowed.any():
        raise d.DesignError(
            "no feasible candidate inside " + dregion.describe() + ": give the rig's "
            "velocities and masses there (--velocities, --masses) or let the design extrapolate "
            "(--extend)"
        )
    infos = d.run_information(
        cand,
        values,
        noise["rel_noise"],
        noise.get("chi_stderr"),
        noise.get("mu_stderr"),
        spreads=spreads,
        duration_exponent=duration_exponent,
        reference_duration=reference_duration,
    )
    p = d.plan(
        F0,
        cand,
        infos,
        values,
        tw,
        n_runs,
        plow_mass=plow_mass,
        domain=domain,
        kind=kind,
        max_repeats=max_repeats,
        allowed=allowed.to_numpy(),
        tests=tests_idx,
    )
    runs = p["runs"]
    pred = predicted_response(runs, values, F0)
    sd = noise["rel_noise"] * np.hypot(pred["pred_re"], pred["pred_im"])
    if duration_exponent and reference_duration:
        sd = sd * (reference_duration / runs["duration"].to_numpy(float)) ** duration_exponent
    runs = pd.concat([runs, pred.assign(run_stderr=sd)], axis=1)
    records = [
        dregion.validity(r.velocity, r.omega, r.plowed_mass)
        for r in runs[["velocity", "omega", "plowed_mass"]].itertuples()
    ]
    if point is not None:
        notes.append(
            f"onset of v_c at m = {point['plow_mass']:g} kg: v_c = {point['v_c']:.3g} m/s, "
            f"<M> = m/mu = {point['plowed_mass']:.3g} kg, omega* = k* v_c = "
            f"{point['omega_star']:.3g} rad/s (k* = {point['k_star']:.3g} 1/m): "
            + verdict_words(
                dregion.validity(point["v_c"], point["omega_star"], point["plowed_mass"])
            )
        )
    return {
        **p,
        "runs": runs,
        "records": records,
        "onset": point,
        "region": dregion,
        "reach": reach(runs),
        "candidates": cand,
        "n_test": int(n_test),
        "notes": notes,
    }
