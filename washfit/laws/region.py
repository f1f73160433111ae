"""Where the laws were measured: the region of the runs that entered the fit, and how far a
prediction lies outside it.

The lift-force laws are fitted on the stage runs of a campaign (``imposed_flat``, and
``rippled_horizontal`` when its G runs enter the fit), each at a velocity v, a plowed mass ⟨M⟩
and an angular frequency ω = k v. A prediction of the stability module uses the laws at its own
(v, ω, ⟨M⟩): v_c and ω* = k* v_c at ⟨M⟩ = m / μ for a plow of mass m. :func:`fitted_region`
describes the runs as

- the convex hull of their (ln v, ln ω) points: ω is measured at each velocity only over the
  wavenumbers imposed there, so a box [v_min, v_max] × [ω_min, ω_max] would call the unmeasured
  corners (high ω at the lowest velocity, low ω at the highest) inside; the hull does not;
- the interval of their ⟨M⟩ (c ∝ ⟨M⟩ is the only law in ⟨M⟩, and the design measures it at
  a few masses, independently of v).

:meth:`FittedRegion.locate` says whether a point is inside and, per dimension, by which factor it
lies above the highest or below the lowest value fitted there (for ω: at that velocity).
Pure numpy; nothing is imported from lmfit or scipy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DIMENSIONS",
    "FittedRegion",
    "annotate",
    "fitted_region",
    "format_factor",
    "from_dict",
    "region_of_fit",
    "short_verdict",
    "validity",
]

#: The dimensions of the region: (key, symbol, unit).
DIMENSIONS = (
    ("velocity", "v", "m s-1"),
    ("omega", "omega", "rad s-1"),
    ("plowed_mass", "<M>", "kg"),
)

#: Relative tolerance of "inside": a prediction at a fitted run's own value is inside.
RTOL = 1e-9


def format_factor(x):
    """A ratio to a range's end in words' form: 1.0017 -> "1.002x", 2.71 -> "2.7x".

    Parameters
    ----------
    x : float
        The ratio. [1]

    Returns
    -------
    str
        Two significant digits of the departure from 1, so that a point just outside never
        prints as "1x".
    """
    if not math.isfinite(x) or x <= 0:
        return f"{x}x"
    dev = abs(x - 1.0)
    if dev >= 0.1 or dev == 0:
        return f"{x:.2g}x"
    decimals = 1 - math.floor(math.log10(dev))  # two significant digits of x - 1
    return f"{x:.{decimals}f}".rstrip("0").rstrip(".") + "x"


def _hull(points):
    """Convex hull of 2-D points, counter-clockwise, collinear points dropped (Andrew's chain).

    One point gives one vertex, collinear points the two ends of their segment.
    """
    pts = sorted(set(map(tuple, np.round(points, 12))))
    if len(pts) <= 2:
        return np.asarray(pts, dtype=float)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1], dtype=float)


def _edges(hull):
    n = len(hull)
    if n == 1:
        return [(hull[0], hull[0])]
    if n == 2:
        return [(hull[0], hull[1])]
    return [(hull[i], hull[(i + 1) % n]) for i in range(n)]


def _column_at(hull, x):
    """[lowest, highest] y of the hull on the vertical line at x, or None when x misses it."""
    ys = []
    for (x0, y0), (x1, y1) in _edges(hull):
        lo, hi = min(x0, x1), max(x0, x1)
        if x < lo - 1e-12 or x > hi + 1e-12:
            continue
        if abs(x1 - x0) < 1e-12:  # a vertical edge: both ends
            ys += [y0, y1]
        else:
            ys.append(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    return (min(ys), max(ys)) if ys else None


def _where(value, lo, hi):
    """(side, factor) of `value` against [lo, hi]: inside 1, above value/hi, below value/lo."""
    if value > hi * (1 + RTOL):
        return "above", value / hi
    if value < lo * (1 - RTOL):
        return "below", value / lo
    return "inside", 1.0


@dataclass(frozen=True)
class FittedRegion:
    """The (v, ω, ⟨M⟩) region of the runs a campaign's laws were fitted on.

    Attributes
    ----------
    scenes : tuple of str
        The scenes whose runs entered the fit.
    n_runs : int
        Runs in the region. [1]
    velocity, omega, plowed_mass : tuple of float
        Lowest and highest value over the runs. [m s-1], [rad s-1], [kg]
    hull : numpy.ndarray
        Vertices of the convex hull of the runs' (ln v, ln ω), counter-clockwise, shape (n, 2).
    """

    scenes: tuple
    n_runs: int
    velocity: tuple
    omega: tuple
    plowed_mass: tuple
    hull: np.ndarray

    def omega_range(self, velocity):
        """The ω fitted at `velocity` (the hull's column there; its nearest end outside).

        Parameters
        ----------
        velocity : float
            Plow velocity. [m s-1]

        Returns
        -------
        tuple of float
            Lowest and highest ω measured at that velocity. [rad s-1]
        """
        lv = math.log(min(max(velocity, self.velocity[0]), self.velocity[1]))
        col = _column_at(self.hull, lv)
        if col is None:  # rounding at an end of the hull
            col = _column_at(self.hull, float(self.hull[np.argmin(abs(self.hull[:, 0] - lv)), 0]))
        return math.exp(col[0]), math.exp(col[1])

    def locate(self, velocity, omega=None, plowed_mass=None):
        """Whether a prediction's (v, ω, ⟨M⟩) lies inside the fitted runs, and how far outside.

        Parameters
        ----------
        velocity : float
            The prediction's velocity. [m s-1]
        omega : float, optional
            Its angular frequency, k v. [rad s-1]
        plowed_mass : float, optional
            Its plowed mass ⟨M⟩ (m / μ for a free plow of mass m). [kg]

        Returns
        -------
        dict
            ``inside`` (bool: every given dimension inside), and per dimension given
            (``velocity``, ``omega``, ``plowed_mass``): ``value``, the fitted ``range`` there
            [lo, hi], ``side`` (inside, above, below) and ``factor`` (value over the range's end
            it passes; 1 inside); ``reason`` in words.

        Raises
        ------
        ValueError
            When a value is not positive and finite.
        """
        given = {"velocity": velocity, "omega": omega, "plowed_mass": plowed_mass}
        out = {}
        for key, value in given.items():
            if value is None:
                continue
            value = float(value)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{key} must be positive and finite, got {value!r}")
            rng = self.omega_range(float(velocity)) if key == "omega" else getattr(self, key)
            side, factor = _where(value, *rng)
            out[key] = {"value": value, "range": list(rng), "side": side, "factor": factor}
        inside = all(d["side"] == "inside" for d in out.values())
        return {"inside": inside, **out, "reason": _reason(out)}

    def to_dict(self):
        """The region as JSON-ready data (stability.json's ``fitted_region``).

        Returns
        -------
        dict
        """
        return {
            "scenes": list(self.scenes),
            "n_runs": self.n_runs,
            "velocity": list(self.velocity),
            "omega": list(self.omega),
            "plowed_mass": list(self.plowed_mass),
            "hull": [[math.exp(a), math.exp(b)] for a, b in self.hull],
        }


def _reason(dims):
    words = {"velocity": ("v", "m/s"), "omega": ("omega", "rad/s"), "plowed_mass": ("<M>", "kg")}
    parts = []
    for key, d in dims.items():
        if d["side"] == "inside":
            continue
        sym, unit = words[key]
        lo, hi = d["range"]
        end = f"highest {hi:.3g}" if d["side"] == "above" else f"lowest {lo:.3g}"
        at = " at that velocity" if key == "omega" else ""
        parts.append(
            f"{sym} = {d['value']:.3g} {unit} is {format_factor(d['factor'])} the {end} {unit} "
            f"fitted{at}"
        )
    return "; ".join(parts) if parts else "inside the fitted runs"


def fitted_region(rows, scenes):
    """The region of the runs that entered the laws' fit.

    Parameters
    ----------
    rows : pandas.DataFrame
        The fitted runs (``laws.fit.select_runs``' rows of the laws actually fitted): columns
        velocity [m s-1], omega [rad s-1], plowed_mass [kg].
    scenes : sequence of str
        The scenes those rows come from (recorded with the region).

    Returns
    -------
    FittedRegion or None
        None when no row has a positive, finite (v, ω, ⟨M⟩).
    """
    cols = [np.asarray(rows[c], dtype=float) for c in ("velocity", "omega", "plowed_mass")]
    ok = np.all([np.isfinite(c) & (c > 0) for c in cols], axis=0) if len(rows) else []
    if not np.any(ok):
        return None
    v, w, m = (c[ok] for c in cols)
    return FittedRegion(
        scenes=tuple(sorted(set(scenes))),
        n_runs=int(ok.sum()),
        velocity=(float(v.min()), float(v.max())),
        omega=(float(w.min()), float(w.max())),
        plowed_mass=(float(m.min()), float(m.max())),
        hull=_hull(np.column_stack([np.log(v), np.log(w)])),
    )


def validity(region, velocity, omega, plowed_mass=None):
    """One prediction against the fitted region, as stability.json's ``campaign_validity``.

    Parameters
    ----------
    region : FittedRegion or None
        :func:`fitted_region` (None: the campaign fitted no laws).
    velocity : float or None
        The prediction's velocity (v_c, or a free run's v). [m s-1]
    omega : float or None
        Its angular frequency, k v. [rad s-1]
    plowed_mass : float or None
        Its plowed mass, m / μ. [kg]

    Returns
    -------
    dict
        ``inside_campaign`` (bool; None when undetermined), ``omega_star`` [rad s-1], per
        dimension ``velocity``, ``omega``, ``plowed_mass`` (value, range, side, factor; None when
        not evaluated), and ``campaign_reason`` in words.
    """
    out = {"inside_campaign": None, "omega_star": _num(omega)}
    out.update({key: None for key, _, _ in DIMENSIONS})
    if region is None or _num(velocity) is None or _num(omega) is None:
        why = "no fitted runs: the laws were not fitted" if region is None else "no prediction"
        return {**out, "campaign_reason": why}
    where = region.locate(velocity, omega, _num(plowed_mass))
    out.update({key: where.get(key) for key, _, _ in DIMENSIONS})
    reason = where["reason"]
    if _num(plowed_mass) is None:
        reason += " (<M> not judged: no mu)"
    return {**out, "inside_campaign": where["inside"], "campaign_reason": reason}


def _num(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) and x > 0 else None


def _prod(a, b):
    a, b = _num(a), _num(b)
    return a * b if a is not None and b is not None else None


def annotate(data, region, mu):
    """Mark every prediction of a stability.json record inside or outside the fitted runs.

    Parameters
    ----------
    data : dict
        stability.json's content; changed in place: ``fitted_region``, ``campaign_range`` (the
        fitted runs' velocity and omega range), and ``campaign_validity`` on each
        ``critical_velocity`` entry (with ``track``: its track mode k*_track at v_c_track), each
        ``fastest_modes`` entry (with ``track``) and on ``power_law``.
    region : FittedRegion or None
        :func:`fitted_region`.
    mu : float or None
        The fitted μ (⟨M⟩ = m / μ). [1]

    Returns
    -------
    dict
        `data`.
    """
    mu = _num(mu)

    def mass(m):
        return m / mu if (mu is not None and _num(m) is not None) else None

    for e in data.get("critical_velocity", []):
        m = mass(e.get("plow_mass"))
        e["campaign_validity"] = validity(
            region, e.get("v_c"), _prod(e.get("k_star"), e.get("v_c")), m
        )
        vt = e.get("v_c_track")
        e["campaign_validity"]["track"] = validity(region, vt, _prod(e.get("k_star_track"), vt), m)
    for e in data.get("fastest_modes", []):
        m, v = mass(e.get("plow_mass")), e.get("velocity")
        e["campaign_validity"] = validity(region, v, _prod(e.get("k_star"), v), m)
        e["campaign_validity"]["track"] = validity(region, v, _prod(e.get("k_star_track"), v), m)
    data["power_law"] = {**data.get("power_law", {}), **_power_law(data, region)}
    data["fitted_region"] = region.to_dict() if region is not None else None
    data["campaign_range"] = (
        {"velocity": list(region.velocity), "omega": list(region.omega)} if region else None
    )
    return data


def _power_law(data, region):
    # The exponent is fitted over the masses whose v_c entered it: inside only if all were.
    law = data.get("power_law") or {}
    lo_hi = law.get("mass_range") or None
    used = [
        e
        for e in data.get("critical_velocity", [])
        if lo_hi and _num(e.get("v_c")) and lo_hi[0] <= e["plow_mass"] <= lo_hi[1]
    ]
    if region is None or not used or law.get("exponent") is None:
        return {"inside_campaign": None, "masses_outside": [], "campaign_reason": "no exponent"}
    outside = [e["plow_mass"] for e in used if not e["campaign_validity"]["inside_campaign"]]
    n = len(used)
    reason = (
        f"all {n} masses' v_c inside the fitted runs"
        if not outside
        else f"{len(outside)} of the {n} masses' v_c outside the fitted runs"
    )
    return {"inside_campaign": not outside, "masses_outside": outside, "campaign_reason": reason}


def region_of_fit(runs, constants):
    """The fitted region of a campaign: the rows its laws used, with the scenes they came from.

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv's rows.
    constants : washfit.records.results.Constants, dict or None
        constants.json (its ``method.G_runs_in_fit`` says whether the G runs entered the fit).

    Returns
    -------
    FittedRegion or None
    """
    from washfit.laws.fit import select_runs  # pandas; only when a region is drawn

    method = getattr(constants, "method", None)
    if method is None and isinstance(constants, dict):
        method = constants.get("method")
    use_g = bool((method or {}).get("G_runs_in_fit")) if isinstance(method, dict) else False
    sel = select_runs(runs)
    parts = [sel["H"]] + ([sel["G"]] if use_g else [])
    rows = [p for p in parts if len(p)]
    if not rows:
        return None
    import pandas as pd

    table = pd.concat(rows)
    return fitted_region(table, table["scene"].astype(str))


def short_verdict(validity_record):
    """A table cell for a ``campaign_validity`` record: "inside", or each dimension outside with
    its factor ("omega 2.9x, <M> 0.59x"), or "" when undetermined.

    Parameters
    ----------
    validity_record : dict or None
        stability.json's ``campaign_validity`` of one prediction. [-]

    Returns
    -------
    str
    """
    rec = validity_record or {}
    if rec.get("inside_campaign") is None:
        return ""
    if rec["inside_campaign"]:
        return "inside"
    words = {"velocity": "v", "omega": "omega", "plowed_mass": "<M>"}
    return ", ".join(
        f"{words[k]} {format_factor(d['factor'])}"
        for k, d in ((k, rec.get(k)) for k in words)
        if isinstance(d, dict) and d.get("side") not in (None, "inside")
    )


def from_dict(data):
    """A :class:`FittedRegion` from stability.json's ``fitted_region`` (:meth:`to_dict`).

    Parameters
    ----------
    data : dict or None
        The record. [-]

    Returns
    -------
    FittedRegion or None
        None for a null record or one without a hull.
    """
    if not isinstance(data, dict) or not data.get("hull"):
        return None
    hull = np.log(np.asarray(data["hull"], dtype=float).reshape(-1, 2))
    return FittedRegion(
        scenes=tuple(data.get("scenes", ())),
        n_runs=int(data.get("n_runs", 0)),
        velocity=tuple(data["velocity"]),
        omega=tuple(data["omega"]),
        plowed_mass=tuple(data["plowed_mass"]),
        hull=hull,
    )
