"""Fixtures of the report tests (washfit.report): a results folder written by hand from the
paper's model.

Values follow the paper's constants (μ = 0.56, χ = 0.9, B0 = 560, C0 = 0.087, v0 = 0.10, ρ = 180)
with a little seeded noise, in the formats of issue 7 and docs/contract.md. One run is named
``<script>alert(1)</script>`` (:data:`INJECTION`) to prove that the HTML escapes what comes from
lab files; ``make_results(out, injection=False)`` names it ``run_bad`` instead.

=========================  ========  ==========================================================
fixture                    scope     what it gives
=========================  ========  ==========================================================
``report_data``            session   ``make_results(out, seed=1, injection=True)``, ``INJECTION``,
                                     the model (``H_true``, ``G_true``, ``sigma_true``, ``MU`` ...)
``report_results``         session   the folder ``make_results(out, injection=False)`` wrote:
                                     read only (tests that change it take a copy)
``report_results_copy``    function  ``report_results_copy(name="out")``: a copy of it in
                                     ``tmp_path / name``, to change
=========================  ========  ==========================================================
"""

from __future__ import annotations

import hashlib
import shutil
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from washfit.records.results import Constants, StabilityReport, Summary

MU, CHI, B0, C0, V0, RHO, G = 0.56, 0.9, 560.0, 0.087, 0.10, 180.0, 9.81
P = MU * G * RHO * CHI
INJECTION = "<script>alert(1)</script>"


def H_true(omega, M, v):
    b = B0 * v
    c = C0 * M * P * v / (v + V0) ** 2
    return -b + 1j * (P * v / omega - c * omega), b, c


def G_true(omega, M, v):
    b = B0 * v
    c = C0 * M * P * v / (v + V0) ** 2
    return b + 1j * (c * omega - P * v / (CHI * omega))


def sigma_true(k, m, v):
    # docs/physics.md, eq. growth (as written; fine away from k -> 0 for a fixture).
    a = MU * G * RHO / (m * v**2)
    bt = B0 / (m * v)
    gm = C0 * G * RHO * CHI / (v + V0) ** 2
    num = (a - gm * k**2) ** 2 + (bt * k) ** 2
    den = (a * CHI - gm * k**2) ** 2 + (bt * k - k**3) ** 2
    return 0.5 * np.log(num / den) + np.log(CHI)


def make_results(out, seed=1, injection=True):
    """Write runs.csv, groups.csv, gcheck.csv, constants.json, stability.json, summary.json."""
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    runs, groups, gcheck, summary_runs = [], [], [], []
    n = 0

    def rid():
        nonlocal n
        n += 1
        return f"run{n:03d}"

    design = [(0.58, v) for v in (0.2, 0.3, 0.5, 0.8)] + [(0.3, 0.5), (1.0, 0.5)]
    for M, v in design:
        wc = (v + V0) / np.sqrt(C0 * M)
        omegas = wc * np.geomspace(1 / 3, 3, 8)
        Hs, ws, es = [], [], []
        for w in omegas:
            H, b, c = H_true(w, M, v)
            err = 0.05 * abs(H) + 2.0
            Hm = H + err * (rng.normal() + 1j * rng.normal())
            chi = CHI + 0.02 * rng.normal()
            r = rid()
            runs.append(
                dict(
                    run_id=r,
                    scene="imposed_flat",
                    status="ok",
                    reason="",
                    flags="",
                    velocity=v,
                    plowed_mass=M,
                    plow_mass=np.nan,
                    wavenumber=w / v,
                    omega=w,
                    n_periods=12.0,
                    H_re=Hm.real,
                    H_im=Hm.imag,
                    H_stderr=err,
                    chi=chi,
                    chi_stderr=0.02,
                    snr=40 + 10 * rng.random(),
                    mean_lift=MU * M * G,
                )
            )
            Hs.append(Hm), ws.append(w), es.append(err)
        # "Fit": the truth nudged by about its error.
        groups.append(
            dict(
                plowed_mass=M,
                velocity=v,
                n_runs=len(omegas),
                b=b * (1 + 0.01 * rng.normal()),
                b_stderr=0.02 * b,
                c=c * (1 + 0.01 * rng.normal()),
                c_stderr=0.03 * c,
                P=P * (1 + 0.01 * rng.normal()),
                P_stderr=0.02 * P,
                omega_c=wc,
                omega_c_stderr=0.03 * wc,
                omega_c_phase=wc * (1 + 0.02 * rng.normal()),
                omega_c_phase_stderr=0.05 * wc,
                redchi=1 + 0.2 * rng.random(),
            )
        )
    # A warned run (lap harmonic) and a failed one with a hostile name.
    runs[3]["status"], runs[3]["flags"], runs[3]["reason"] = (
        "warn",
        "lap_harmonic;few_periods",
        "excitation within the resolution of lap harmonic 4",
    )
    bad = INJECTION if injection else "run_bad"
    runs.append(
        dict(
            run_id=bad,
            scene="imposed_flat",
            status="failed",
            reason="telemeter_rear: all samples at the error level",
            flags="",
        )
    )
    # rippled_horizontal (Fig. 7).
    M, v = 1.0, 1.5
    wc = (v + V0) / np.sqrt(C0 * M)
    for w in wc * np.geomspace(0.4, 2.5, 7):
        Gt = G_true(w, M, v)
        err = 0.05 * abs(Gt) + 2
        Gm = Gt + err * (rng.normal() + 1j * rng.normal())
        r = rid()
        runs.append(
            dict(
                run_id=r,
                scene="rippled_horizontal",
                status="ok",
                reason="",
                flags="",
                velocity=v,
                plowed_mass=M,
                wavenumber=w / v,
                omega=w,
                n_periods=20.0,
                G_re=Gm.real,
                G_im=Gm.imag,
                G_stderr=err,
                snr=30.0,
            )
        )
        d = (Gm - Gt) / err
        gcheck.append(
            dict(
                run_id=r,
                omega=w,
                G_re=Gm.real,
                G_im=Gm.imag,
                G_stderr=err,
                G_pred_re=Gt.real,
                G_pred_im=Gt.imag,
                z=np.sqrt((d.real**2 + d.imag**2) / 2),
            )
        )
    # free_growth (Fig. 8): m = 0.25 kg, three velocities, shaped wavelengths.
    m = 0.25
    for v in (0.6, 0.8, 1.1):
        for lam in (0.12, 0.2, 0.3, 0.45):
            k = 2 * np.pi / lam
            s = sigma_true(k, m, v) + 0.003 * rng.normal()
            runs.append(
                dict(
                    run_id=rid(),
                    scene="free_growth",
                    status="ok",
                    reason="",
                    flags="",
                    velocity=v,
                    plow_mass=m,
                    plowed_mass=m / MU,
                    wavenumber=k,
                    sigma=s,
                    sigma_stderr=0.004,
                    snr=25.0,
                    n_periods=float("nan"),
                )
            )
    # free_flat (Fig. 9 bottom): k_exp near k_th on the track's modes.
    L = 5.0
    for m, v in ((0.1, 1.0), (0.25, 1.2), (0.25, 1.5), (0.5, 1.6)):
        kgrid = 2 * np.pi * np.arange(1, 200) / L
        kth = float(kgrid[np.argmax(sigma_true(kgrid, m, v))])
        runs.append(
            dict(
                run_id=rid(),
                scene="free_flat",
                status="ok",
                reason="",
                flags="",
                velocity=v,
                plow_mass=m,
                k_dominant=kth + 2 * np.pi / L * rng.integers(-1, 2),
                k_th=kth,
                growth="grew",
                snr=20.0,
            )
        )
    cols = [
        "run_id",
        "scene",
        "status",
        "reason",
        "flags",
        "velocity",
        "plowed_mass",
        "plow_mass",
        "wavenumber",
        "omega",
        "n_periods",
        "H_re",
        "H_im",
        "H_stderr",
        "G_re",
        "G_im",
        "G_stderr",
        "chi",
        "chi_stderr",
        "mean_lift",
        "snr",
        "sigma",
        "sigma_stderr",
        "k_dominant",
        "growth",
        "k_th",
    ]
    pd.DataFrame(runs, columns=cols).to_csv(out / "runs.csv", index=False)
    pd.DataFrame(groups).to_csv(out / "groups.csv", index=False)
    pd.DataFrame(gcheck).to_csv(out / "gcheck.csv", index=False)
    names = ["B0", "C0", "v0", "P"]
    corr = [
        [1, 0.1, 0.05, -0.2],
        [0.1, 1, 0.93, -0.4],
        [0.05, 0.93, 1, -0.3],
        [-0.2, -0.4, -0.3, 1],
    ]
    constants = {
        "B0": {"value": 565.0, "stderr": 6.0, "unit": "kg m-1 s-1"},
        "C0": {"value": 0.0884, "stderr": 0.002, "unit": "m2 kg-1"},
        "v0": {"value": 0.104, "stderr": 0.006, "unit": "m s-1"},
        "chi": {"value": 0.902, "stderr": 0.004, "unit": "1"},
        "mu": {"value": 0.559, "stderr": 0.003, "unit": "1"},
        "rho": {
            "value": None,
            "stderr": None,
            "unit": "kg m-2",
            "reason": "no run weighed the plowed mass",
        },
        "P": {"value": P * 1.004, "stderr": 9.0, "unit": "N m-2"},
        "tier": "accurate",
        "method": {"tier": "accurate", "groups": "lmfit HModel"},
        "fit_statistics": {"redchi": 1.07, "n_runs": 48},
        "correlation": {"names": names, "matrix": corr},
    }
    # Written through the results layer, in the one layout washfit analyze writes.
    Constants.from_json(constants).write(out / "constants.json")
    masses = [0.1, 0.25, 0.5, 1.0, 2.0]
    crit = [
        dict(
            plow_mass=mm,
            v_c=1.7 * mm**0.35,
            v_c_stderr=0.03 * 1.7 * mm**0.35,
            k_star=30.0 * (0.25 / mm) ** 0.2,
            k_star_track=2 * np.pi * round(30 * (0.25 / mm) ** 0.2 * L / (2 * np.pi)) / L,
            extrapolated=bool(1.7 * mm**0.35 > 2.0),
        )
        for mm in masses
    ]
    StabilityReport(
        status="ok",
        domain={"velocity": [0.2, 2.0], "wavenumber": [10.0, 125.0]},
        track_length=L,
        critical_velocity=crit,
        power_law={"exponent": 0.352, "exponent_stderr": 0.01, "mass_range": [0.1, 1.0]},
    ).write(out / "stability.json")
    for r in runs:
        summary_runs.append(
            {
                "path": f"raw/{r['run_id']}.tdms",
                "run_id": r["run_id"],
                "status": r["status"],
                "reason": r["reason"],
                "sha256": hashlib.sha256(r["run_id"].encode()).hexdigest(),
            }
        )
    summary_runs.append(
        {
            "path": "raw/notes.csv",
            "run_id": None,
            "status": "failed",
            "reason": "CSV without its JSON sidecar",
        }
    )
    stages = {
        name: {"status": "done", "elapsed": t}
        for name, t in (("runs", 3.2), ("laws", 0.4), ("stability", 0.2))
    }
    Summary(
        counts={
            "ok": sum(r["status"] == "ok" for r in runs),
            "warn": sum(r["status"] == "warn" for r in runs),
            "failed": 1 + sum(r["status"] == "failed" for r in runs),
        },
        runs=summary_runs,
        stages=stages,
        inputs={r["path"]: r["sha256"] for r in summary_runs if r.get("sha256")},
        versions={"washfit": "0.1.0", "numpy": np.__version__},
        settings={"tier": "accurate", "executor": "serial"},
        command=["washfit", "analyze", "synthetic_data/example", "--out", "out"],
    ).write(out / "summary.json")
    return out


@pytest.fixture(scope="session")
def report_data():
    """``make_results``, ``INJECTION`` and the model the results folder is written from."""
    return SimpleNamespace(
        MU=MU,
        CHI=CHI,
        B0=B0,
        C0=C0,
        V0=V0,
        RHO=RHO,
        G=G,
        P=P,
        INJECTION=INJECTION,
        H_true=H_true,
        G_true=G_true,
        sigma_true=sigma_true,
        make_results=make_results,
    )


@pytest.fixture(scope="session")
def report_results(tmp_path_factory):
    """The results folder of ``make_results(out, injection=False)``, written once per session:
    read only."""
    return make_results(tmp_path_factory.mktemp("report_results") / "out", injection=False)


@pytest.fixture
def report_results_copy(report_results, tmp_path):
    """``report_results_copy(name="out")``: a copy of :func:`report_results` in ``tmp_path / name``
    (the same bytes as ``make_results(tmp_path / name, injection=False)`` writes)."""

    def copy(name="out"):
        return shutil.copytree(report_results, tmp_path / name)

    return copy
