"""washfit.design.optimal: whole-lap records, Fisher information, targets, the optimal choice,
the TOML."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest

from washfit.demod.lockin import lap_confusion
from washfit.design import config as dc
from washfit.design import optimal as d
from washfit.design.fisher import PAPER_TRUTH, crb, paper_design, synthetic_runs, truth_P

TRUTH = dict(PAPER_TRUTH, P=truth_P(PAPER_TRUTH))


@pytest.mark.parametrize("v", [0.2, 0.37, 0.5, 1.2, 2.0])
@pytest.mark.parametrize("k", [0.9, 1.2566370614359172, 3.3, 6.283185307179586, 12.0, 40.0])
def test_whole_lap_record_is_between_harmonics_on_whole_laps(v, k):
    L = 5.0
    r = d.whole_lap_record(k, v, L, min_periods=8, min_duration=20.0)
    lap_omega = 2 * math.pi * v / L
    assert r["duration"] == pytest.approx(r["n_laps"] * L / v, rel=1e-15)
    assert r["duration"] >= 20.0 - 1e-9 and r["n_periods"] >= 8
    # whole periods: omega T = 2 pi n
    assert r["omega"] * r["duration"] / (2 * math.pi) == pytest.approx(r["n_periods"], rel=1e-12)
    assert r["harmonic_distance"] >= 2
    assert lap_confusion(r["omega"], lap_omega, r["duration"]) is None
    j, j1 = r["between"]
    assert j * 2 * math.pi / L < r["wavenumber"] < j1 * 2 * math.pi / L
    # the excitation moves by at most one lap harmonic spacing from the one asked for
    assert abs(r["wavenumber"] - k) <= 2 * math.pi / L


def test_whole_lap_record_refuses_a_bad_velocity():
    with pytest.raises(d.DesignError, match="velocity"):
        d.whole_lap_record(3.0, 0.0, 5.0)


def test_campaign_information_gives_the_cramer_rao_bounds_of_fisher_crb():
    runs = synthetic_runs(seed=4)
    F, per = d.campaign_information(runs, TRUTH)
    assert np.allclose(per.sum(axis=0), F)
    bound = crb(runs)
    for name in ("B0", "C0", "v0", "P", "chi", "mu"):
        _, g = d.target_gradient(name, TRUTH)
        assert d.predicted_stderr(F, g) == pytest.approx(bound[name], rel=1e-9), name


def test_run_information_of_a_design_is_its_campaigns():
    # a candidate's information at rel noise r equals that of the same run in a runs table
    runs = synthetic_runs(seed=5, rel_noise=0.15)
    h = runs[runs["scene"] == "imposed_flat"].iloc[:7]
    info = d.run_information(h, TRUTH, 0.15, chi_stderr=0.02, mu_stderr=0.02 * 0.56)
    _, per = d.campaign_information(h, TRUTH)
    assert np.allclose(info, per, rtol=1e-12, atol=0)


def test_v_c_gradient_is_the_linear_change_of_v_c():
    val, g = d.target_gradient("v_c", TRUTH, plow_mass=0.25)
    assert val == pytest.approx(0.980, abs=2e-3)  # README: 0.980 m/s at 0.25 kg
    rng = np.random.default_rng(0)
    x = np.array([TRUTH[n] for n in d.BASIS])
    for _ in range(3):
        dx = x * 1e-4 * rng.standard_normal(6)
        moved = dict(zip(d.BASIS, x + dx))
        got = d.target_value("v_c", moved, plow_mass=0.25) - val
        assert got == pytest.approx(g @ dx, rel=2e-3)


def test_k_star_gradient_is_the_linear_change_of_k_star():
    val, g = d.target_gradient("k_star", TRUTH, plow_mass=0.25)
    x = np.array([TRUTH[n] for n in d.BASIS])
    dx = x * 1e-4 * np.array([1, -1, 1, 1, -1, 1])
    got = d.target_value("k_star", dict(zip(d.BASIS, x + dx)), plow_mass=0.25) - val
    assert got == pytest.approx(g @ dx, rel=2e-3)


def test_v_c_outside_the_domain_is_refused():
    # m = 2 kg: no instability below 2 m/s (README), so v_c's variance cannot be linearised
    with pytest.raises(d.DesignError, match="not inside"):
        d.target_gradient("v_c", TRUTH, plow_mass=2.0)
    with pytest.raises(d.DesignError, match="plow mass"):
        d.target_gradient("v_c", TRUTH)


def test_information_shares_are_nonnegative_and_sum_to_one():
    runs = synthetic_runs(seed=6)
    F, per = d.campaign_information(runs, TRUTH)
    for name in ("B0", "v0", "v_c"):
        _, g = d.target_gradient(name, TRUTH, plow_mass=0.25)
        s = d.information_shares(per, F, g)
        assert s.min() >= -1e-12 and s.sum() == pytest.approx(1.0, rel=1e-9)


def _small_problem():
    runs = synthetic_runs(seed=7)
    F0, _ = d.campaign_information(runs, TRUTH)
    cand = d.candidate_grid(
        [0.2, 0.8, 1.6], [0.3, 1.5], TRUTH["C0"], TRUTH["v0"], omega_ratios=[0.4, 1.0, 2.5]
    )
    infos = d.run_information(cand, TRUTH, 0.15, 0.02, 0.0112)
    return F0, cand, infos


@pytest.mark.parametrize("target", ["v0", "v_c"])
def test_exchange_finds_the_brute_force_optimum(target):
    F0, _, infos = _small_problem()
    _, g = d.target_gradient(target, TRUTH, plow_mass=0.25)
    n = 3
    best = min(
        d.predicted_stderr(F0 + infos[list(c)].sum(axis=0), g)
        for c in itertools.combinations_with_replacement(range(len(infos)), n)
    )
    idx = d.choose_runs(F0, infos, n, G=g[:, None])
    got = d.predicted_stderr(F0 + infos[idx].sum(axis=0), g)
    assert got == pytest.approx(best, rel=1e-6)
    # and it beats every candidate repeated n times, and the greedy choice alone
    greedy = d.choose_runs(F0, infos, n, G=g[:, None], exchange=False)
    assert got <= d.predicted_stderr(F0 + infos[greedy].sum(axis=0), g) * (1 + 1e-12)


def test_max_repeats_and_d_criterion():
    F0, _, infos = _small_problem()
    idx = d.choose_runs(F0, infos, 6, kind="D", max_repeats=1)
    assert len(set(idx.tolist())) == 6
    dets = [
        np.linalg.slogdet(F0 + infos[list(c)].sum(axis=0))[1]
        for c in itertools.combinations(range(len(infos)), 2)
    ]
    two = d.choose_runs(F0, infos, 2, kind="D", max_repeats=1)
    assert np.linalg.slogdet(F0 + infos[two].sum(axis=0))[1] == pytest.approx(max(dets), rel=1e-9)


def test_plan_orders_the_runs_by_what_they_buy():
    F0, cand, infos = _small_problem()
    p = d.plan(F0, cand, infos, TRUTH, "v_c:1,v0:2", 5, plow_mass=0.25)
    assert list(p["targets"]) == ["v_c", "v0"]
    for t in ("v_c", "v0"):
        after = p["runs"][f"{t}_stderr_after"].to_numpy()
        assert after[-1] == pytest.approx(p["targets"][t]["stderr_after"])
        assert p["targets"][t]["stderr_after"] < p["targets"][t]["stderr_now"]
    with pytest.raises(d.DesignError, match="target must be one of"):
        d.plan(F0, cand, infos, TRUTH, "sigma", 2)


def test_force_peak_keeps_the_simulators_runs_below_the_rails():
    # the paper's grid at 1.5 kg and 3 omega_c clips in the simulator (noise rms ~ 8 N)
    c = pd.DataFrame(
        {
            "scene": ["imposed_flat"] * 2,
            "velocity": [0.3, 1.2],
            "plowed_mass": [0.58, 1.5],
            "omega": [1.6, 15.4566],
            "duration": [50.0, 33.33],
        }
    )
    pk = d.force_peak(c, TRUTH, 0.15)
    assert pk[0] < d.lift_limit() < pk[1]
    assert d.lift_limit() == pytest.approx((10 - 1e-3) * 0.9985 / 0.52 - 0.012 / 0.52, rel=1e-3)


def test_designed_config_reads_back_and_simulates_between_harmonics(tmp_path):
    import washfit.io
    from washfit.demod.transfer import analyze_run
    from washfit.simulate import simulate_campaign
    from washfit.simulate.config import load_config

    runs = synthetic_runs(seed=8)
    F0, _ = d.campaign_information(runs, TRUTH)
    cand = d.candidate_grid(
        [1.2, 2.0],
        [0.3, 0.58],
        TRUTH["C0"],
        TRUTH["v0"],
        omega_ratios=[0.5, 1.0, 2.0],
        min_duration=10.0,
    )
    cand = cand[d.force_peak(cand, TRUTH, 0.15) < d.lift_limit()].reset_index(drop=True)
    infos = d.run_information(cand, TRUTH, 0.15, 0.02, 0.0112)
    p = d.plan(F0, cand, infos, TRUTH, "v0", 2, plow_mass=0.25)
    text = dc.config_text(p["runs"], p["targets"], TRUTH, name="next", seed=3)
    path = tmp_path / "next.toml"
    path.write_text(text)
    cfg = load_config(path)
    assert [r.run_id for r in cfg.runs] == [dc.run_id(i, r) for i, r in p["runs"].iterrows()]
    for spec, (_, row) in zip(cfg.runs, p["runs"].iterrows()):
        assert spec.wavenumber == row["wavenumber"] and spec.duration == row["duration"]
        assert spec.velocity == row["velocity"] and spec.plowed_mass == row["plowed_mass"]
    assert "# run 1 of 2" in text and "between lap harmonics" in text
    simulate_campaign(path, tmp_path / "sim", only=[cfg.runs[0].run_id])
    ds = washfit.io.read_run(next((tmp_path / "sim").glob("*.tdms")))
    row = analyze_run(ds, tier="fast")
    assert "confounded_lap_harmonic" not in (row.get("flags") or "")
    H = complex(row["H_re"], row["H_im"])
    from washfit.model.models import H_law

    s = cfg.runs[0]
    Ht = complex(
        H_law(
            s.velocity * s.wavenumber,
            s.velocity,
            s.plowed_mass,
            *(TRUTH[n] for n in ("B0", "C0", "v0", "P")),
        )[()]
    )
    assert abs(H - Ht) < 5 * row["H_stderr"]


def test_empty_feasible_grid_is_an_error():
    with pytest.raises(d.DesignError, match="no feasible run"):
        d.candidate_grid([0.5], [0.58], TRUTH["C0"], TRUTH["v0"], omega_range=(1e3, 2e3))


def test_missing_constant_is_named():
    with pytest.raises(d.DesignError, match="rho|chi|missing"):
        d.target_gradient("v_c", {k: v for k, v in TRUTH.items() if k != "chi"}, plow_mass=0.25)


@pytest.mark.slow
def test_predicted_stderr_matches_the_realised_rms_error():
    # 40 table-level campaigns of the paper's design + 12 runs designed for v_c (the bench's
    # route; 200 campaigns and both targets in `python -m benchmarks.design`): the RMS error over
    # 40 campaigns has ~11 % sampling error, so 0.75-1.3 is about a ±2.5 sigma band
    from benchmarks.design import one_campaign

    rng = np.random.default_rng(123)
    base = paper_design(truth=PAPER_TRUTH)
    rows = []
    for i in range(40):
        rows += one_campaign(i, rng, 12, dict(PAPER_TRUTH), base, targets=("v_c",), with_grid=False)
    g = pd.DataFrame(rows)
    assert len(g) == 40
    realised = math.sqrt(np.mean(g["error_design"] ** 2))
    predicted = math.sqrt(np.mean(g["pred_design"] ** 2))
    assert 0.75 < realised / predicted < 1.3
    # the designed runs shrink the error: realised, and predicted more than the grid's
    assert realised < math.sqrt(np.mean(g["error_base"] ** 2))
    assert np.all(g["pred_design"] < g["pred_grid"])


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    """A results folder as `washfit analyze` leaves it: runs.csv and the fit's constants.json."""
    from washfit.laws.fit import fit_campaign

    out = tmp_path_factory.mktemp("analysed")
    runs = synthetic_runs(seed=11)
    runs.to_csv(out / "runs.csv", index=False)
    fit_campaign(runs, tier="accurate", profile=False).save(out)
    return out


def test_cli_design_writes_a_config_and_prints_now_and_after(analysed, tmp_path, capsys):
    from washfit.cli import main
    from washfit.simulate.config import load_config

    out = tmp_path / "next.toml"
    code = main(
        [
            "design",
            str(analysed),
            "--target",
            "v_c",
            "--plow-mass",
            "0.25",
            "--runs",
            "4",
            "--out",
            str(out),
            "--velocities",
            "0.5",
            "1.2",
            "--max-repeats",
            "2",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "v_c at m = 0.25 kg" in text and "predicted stderr now" in text
    from washfit.design.campaign import load_campaign, run_spreads

    spreads = run_spreads(load_campaign(analysed)[1])
    # the fit may or may not estimate the sand's spread: the output says which
    assert ("spread of the laws is included" in text) == bool(spreads)
    assert ("spread of the laws is not included" in text) == (not spreads)
    cfg = load_config(out)
    # 4 runs for v_c: 3 chosen on the rig's velocities, 1 test run at the onset (v near v_c)
    assert len(cfg.runs) == 4 and {r.velocity for r in cfg.runs[:3]} <= {0.5, 1.2}
    assert "a test run (onset" in out.read_text()
    settings = [(r.velocity, r.plowed_mass, r.wavenumber) for r in cfg.runs[:3]]
    assert max(settings.count(s) for s in settings) <= 2
    line = next(x for x in out.read_text().splitlines() if x.startswith("# target v_c"))
    now = float(line.split("now ")[1].split(",")[0])
    after = float(line.split("after the 3 runs chosen ")[1].split(",")[0])
    both = float(line.split("with the 1 test runs too ")[1].split()[0])
    assert both < after < now


def test_cli_design_errors_name_the_file_and_the_option(tmp_path, analysed, capsys):
    from washfit.cli import main

    assert (
        main(
            [
                "design",
                str(tmp_path),
                "--target",
                "v0",
                "--runs",
                "2",
                "--out",
                str(tmp_path / "x.toml"),
            ]
        )
        == 1
    )
    assert f"{tmp_path / 'constants.json'}: no such file" in capsys.readouterr().err
    assert (
        main(
            [
                "design",
                str(analysed),
                "--target",
                "k_star",
                "--runs",
                "2",
                "--out",
                str(tmp_path / "x.toml"),
            ]
        )
        == 1
    )
    assert "--plow-mass" in capsys.readouterr().err
    assert (
        main(
            [
                "design",
                str(analysed),
                "--target",
                "v0",
                "--runs",
                "2",
                "--scene",
                "rippled_horizontal",
                "--out",
                str(tmp_path / "x.toml"),
            ]
        )
        == 1
    )
    assert "G_runs_in_fit" in capsys.readouterr().err
    assert (
        main(
            [
                "design",
                str(analysed),
                "--target",
                "v0",
                "--runs",
                "2",
                "--scene",
                "sandpit",
                "--out",
                str(tmp_path / "x.toml"),
            ]
        )
        == 1
    )
    assert "fisher stage" in capsys.readouterr().err
    assert (
        main(
            [
                "design",
                str(analysed),
                "--target",
                "v0",
                "--runs",
                "0",
                "--out",
                str(tmp_path / "x.toml"),
            ]
        )
        == 1
    )
    assert "at least 1" in capsys.readouterr().err
    assert not (tmp_path / "x.toml").exists()


def test_report_design_section_shares_add_up(analysed):
    from washfit.report.design_section import design_section
    from washfit.report.load import load_results

    sec = design_section(load_results(analysed))
    shares, top, nxt = sec.tables
    cols = shares.columns[4:]
    assert "v0" in cols and "B0" in cols
    for j, _ in enumerate(cols):
        assert sum(float(r[4 + j]) for r in shares.rows) == pytest.approx(
            100.0, abs=0.1 * len(shares.rows)
        )
    assert len(top.rows) == len(cols)
    # v_c at 0.25 kg is not in this folder's stability (no stability.json): B0, C0, v0 only
    assert [r[0] for r in nxt.rows] == ["B0", "C0", "v0"]
    assert "spread of the laws is" in nxt.note  # says whether the prediction includes it


def test_scenes_and_records_follow_the_scene_registry():
    from washfit.records import schema

    assert set(d.design_scenes()) == set(schema.scenes_feeding("fisher"))
    # a shaped ripple must close on the track: the registry's rippled_horizontal is no whole_laps
    c = d.candidate_grid([1.5], [1.0], TRUTH["C0"], TRUTH["v0"], scene="rippled_horizontal")
    j = c["wavenumber"] * 5.0 / (2 * math.pi)
    assert np.allclose(j, np.round(j)) and (c["harmonic_distance"] == 0).all()
    assert dc.run_id(0, c.iloc[0]).startswith("DZ01-RH-")
    with pytest.raises(d.DesignError, match="fisher"):
        d.run_information(c.assign(scene="free_flat"), TRUTH, 0.15)


def test_run_to_run_spread_adds_the_fits_per_run_variances():
    # issue 14's random effects: Re H gets b^2 tau_B0^2, Im H (Im H)^2 tau_P^2 + (c w)^2 tau_C0^2
    runs = synthetic_runs(seed=12)
    h = runs[runs["scene"] == "imposed_flat"].iloc[:9].reset_index(drop=True)
    tau = {"B0": 0.1, "C0": 0.08, "P": 0.05, "chi": 0.05, "mu": 0.01}
    with_ = d.run_information(h, TRUTH, 0.15, 0.02, 0.0112, spreads=tau)
    without = d.run_information(h, TRUTH, 0.15, 0.02, 0.0112)
    v, w, M = h["velocity"].to_numpy(), h["omega"].to_numpy(), h["plowed_mass"].to_numpy()
    from washfit.model.models import H_law

    H = H_law(w, v, M, *(TRUTH[n] for n in ("B0", "C0", "v0", "P")))
    s2 = (0.15 * np.abs(H)) ** 2
    # B0 enters Re H only (dRe H/dB0 = -v)
    assert np.allclose(with_[:, 0, 0], v**2 / (s2 + (TRUTH["B0"] * v * 0.1) ** 2), rtol=1e-12)
    assert np.allclose(with_[:, 4, 4], 1 / (0.02**2 + 0.05**2), rtol=1e-12)
    c = TRUTH["C0"] * M * TRUTH["P"] * v / (v + TRUTH["v0"]) ** 2
    im_var = s2 + (H.imag * 0.05) ** 2 + (c * w * 0.08) ** 2
    assert np.allclose(
        with_[:, 3, 3],
        (v / w - TRUTH["C0"] * M * v * w / (v + TRUTH["v0"]) ** 2) ** 2 / im_var,
        rtol=1e-10,
    )
    F0, _ = d.campaign_information(runs, TRUTH)
    F1, _ = d.campaign_information(runs, TRUTH, spreads=tau)
    _, g = d.target_gradient("v_c", TRUTH, plow_mass=0.25)
    assert d.predicted_stderr(F1, g) > d.predicted_stderr(F0, g)
    assert all(np.all(np.diag(a) <= np.diag(b) + 1e-15) for a, b in zip(with_, without))


def test_spreads_are_read_from_the_constants_as_the_fit_writes_them():
    from washfit.design.campaign import run_spreads

    c = {
        "B0": {"value": 560.0, "spread": {"value": 56.0, "stderr": 5.0, "unit": "kg m-1 s-1"}},
        "C0": {"value": 0.087},
        "P": {"value": 900.0, "spread": {"value": 0.0, "stderr": None}},
        "chi": {"value": 0.9, "spread": {"value": 0.05, "stderr": 0.01, "unit": "1"}},
        "mu": {"value": None, "reason": "no mean lift"},
    }
    assert run_spreads(c) == pytest.approx({"B0": 0.1, "P": 0.0, "chi": 0.05})
    assert run_spreads({}) == {}


def test_duration_exponent_scales_the_information_with_the_record_length():
    c = d.candidate_grid([0.5], [0.58], TRUTH["C0"], TRUTH["v0"], omega_ratios=[0.5, 2.0])
    flat = d.run_information(c, TRUTH, 0.15, 0.02, 0.0112)
    white = d.run_information(
        c, TRUTH, 0.15, 0.02, 0.0112, duration_exponent=0.5, reference_duration=40.0
    )
    ratio = c["duration"].to_numpy() / 40.0  # information ∝ 1/stderr² ∝ T
    assert np.allclose(white[:, :4, :4], flat[:, :4, :4] * ratio[:, None, None], rtol=1e-12)
    with pytest.raises(d.DesignError, match="reference_duration"):
        d.run_information(c, TRUTH, 0.15, duration_exponent=0.5)


@pytest.mark.parametrize("seed", [1, 3])
def test_stderr_now_is_the_global_fits_stderr(seed):
    # the design's "now" is the Cramér–Rao stderr at the fitted constants: the global fit's own
    # covariance, without the fit's Birge scale max(1, sqrt(redchi)) (seed 3: redchi > 1)
    from washfit.design.campaign import constants_values, run_spreads
    from washfit.laws.fit import fit_campaign

    runs = synthetic_runs(seed=seed)
    c = fit_campaign(runs, tier="accurate", profile=False).constants
    vals = constants_values(c)
    F, _ = d.campaign_information(runs, vals, spreads=run_spreads(c))
    scale = c["fit_statistics"].get("stderr_scale") or 1.0
    for n in ("B0", "C0", "v0", "P"):
        _, g = d.target_gradient(n, vals)
        assert d.predicted_stderr(F, g) * scale == pytest.approx(c[n]["stderr"], rel=0.05), n
