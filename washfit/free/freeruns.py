"""The paper's test of the model, from a campaign's free runs: measured v_c(m) and k_exp against the
prediction. Tables in, plain JSON-able records out (for ``stability.json``); where each prediction
stands against the runs the laws were fitted on is :mod:`washfit.laws.region`.

* :func:`measured_critical_velocity`: per plow mass, the ladder of its free runs' velocities and
  the growth of their fastest mode (free_growth: the shaped mode; free_flat: the fastest measured
  mode) -> :func:`washfit.free.ladder.ladder_critical_velocity` (Fig. 10 top, circles).
* :func:`measured_wavenumbers`: per free_flat run, k_exp (the dominant wavenumber of the last
  bed, and the fastest measured mode) against k_th, the fastest track mode the constants predict
  (Fig. 10 bottom).
"""

from __future__ import annotations

import math

import numpy as np

from washfit.free.ladder import ladder_critical_velocity

__all__ = [
    "measured_critical_velocity",
    "measured_wavenumbers",
]


def _finite(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _rows(runs, scenes):
    if runs is None or len(runs) == 0 or "scene" not in runs:
        return runs.iloc[:0] if runs is not None else None
    r = runs[runs["scene"].isin(scenes)]
    if "status" in r:
        r = r[r["status"].isin(["ok", "warn"])]
    return r


def _modes(rows):
    # Which mode each run's sigma is: a shaped run's own wavenumber; "fastest" for a run whose
    # pattern emerges by itself (its sigma is the fastest measured mode, whichever it was), so
    # that such runs at one velocity are replicates of one another.
    from washfit.records.schema import scene

    k = rows["wavenumber"] if "wavenumber" in rows else [float("nan")] * len(rows)
    return [
        f"k={float(kk):.6g}" if scene(sc).excited else "fastest"
        for sc, kk in zip(rows["scene"], k, strict=True)
    ]


def measured_critical_velocity(runs, free_scenes=("free_growth", "free_flat")):
    """Measured v_c per plow mass from the campaign's free runs (a ladder of velocities each).

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv rows (scene, status, plow_mass, velocity, sigma, sigma_stderr). [-]
    free_scenes : tuple of str, optional
        The scenes whose sigma is a fastest mode's growth. [-]

    Returns
    -------
    list of dict
        Per plow mass (increasing): ``plow_mass`` [kg], ``v_c``, ``v_c_low``, ``v_c_high``
        [m s-1] (null where not bounded), ``n_runs``, ``method``, ``status``, ``reason``,
        ``rule`` and the ladder (``velocities`` [m s-1], ``sigma`` [1], ``sigma_stderr`` [1]).
        Empty when the campaign has no free run with a measured sigma.
    """
    r = _rows(runs, free_scenes)
    if r is None or r.empty:
        return []
    out = []
    masses = sorted({m for m in (_finite(x) for x in r["plow_mass"]) if m and m > 0})
    for m in masses:
        sel = r[np.isclose(r["plow_mass"].astype(float), m, rtol=1e-9, atol=0.0)]
        rec = ladder_critical_velocity(
            sel["velocity"].astype(float).to_numpy(),
            sel["sigma"].astype(float).to_numpy(),
            sel["sigma_stderr"].astype(float).to_numpy(),
            mode=_modes(sel),
        )
        out.append(
            {
                "plow_mass": m,
                **{k: (_finite(v) if isinstance(v, float) else v) for k, v in rec.items()},
            }
        )
    return out


def measured_wavenumbers(runs, k_th=None):
    """k_exp of every free_flat run whose bed grew, with the predicted k_th on the track's modes.

    Parameters
    ----------
    runs : pandas.DataFrame
        runs.csv rows (free_flat: run_id, plow_mass, velocity, k_dominant, k_fastest, growth). [-]
    k_th : callable, optional
        (plow_mass, velocity) -> the fastest track mode the constants predict [m-1]; None when
        the campaign has no constants.

    Returns
    -------
    list of dict
        ``run_id``, ``plow_mass`` [kg], ``velocity`` [m s-1], ``k_exp`` (dominant wavenumber)
        [m-1], ``k_fastest`` (fastest measured mode) [m-1], ``growth``, ``k_th_track`` [m-1]
        (null without constants), ``ratio`` (k_exp / k_th_track).
    """
    r = _rows(runs, ("free_flat",))
    if r is None or r.empty:
        return []
    out = []
    for _, row in r.iterrows():
        m, v = _finite(row.get("plow_mass")), _finite(row.get("velocity"))
        k_exp = _finite(row.get("k_dominant"))
        kt = _finite(k_th(m, v)) if (k_th is not None and m and v) else None
        out.append(
            {
                "run_id": str(row.get("run_id", "")),
                "plow_mass": m,
                "velocity": v,
                "k_exp": k_exp,
                "k_fastest": _finite(row.get("k_fastest")),
                "growth": str(row.get("growth", "") or ""),
                "k_th_track": kt,
                "ratio": (k_exp / kt) if (k_exp and kt) else None,
            }
        )
    return out
