"""washfit.design.evidence: a design inside the runs the laws were fitted on (or as far beyond
them as asked), test runs at the onset of v_c, and each proposed run's validity."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from washfit.design import evidence as ev
from washfit.design import optimal as d
from washfit.design.fisher import PAPER_TRUTH, paper_design, synthetic_runs, truth_P
from washfit.laws import region as lr
from washfit.model.models import H_law, H_law_jacobian

TRUTH = dict(PAPER_TRUTH, P=truth_P(PAPER_TRUTH))
NOISE = {"rel_noise": 0.15, "chi_stderr": 0.02, "mu_stderr": 0.0112}
GRID = {"velocities": (0.2, 0.3, 0.5, 0.8, 1.2, 1.6, 2.0), "masses": (0.3, 0.58, 1.0, 1.5)}
FIT = {"method": {"G_runs_in_fit": False}}


def _campaign(seed=5):
    runs = synthetic_runs(seed=seed)
    F0, _ = d.campaign_information(runs, TRUTH)
    return runs, F0


def _propose(target="v_c", n_runs=12, extend=None, **kw):
    runs, F0 = _campaign()
    region = ev.design_region(runs, FIT, extend)
    kw = {**GRID, "plow_mass": 0.25, **kw}
    return ev.propose(F0, TRUTH, target, n_runs, region, NOISE, **kw), region


def test_parse_extend_reads_one_factor_or_one_per_dimension():
    assert ev.parse_extend(None) == {"velocity": 1.0, "omega": 1.0, "plowed_mass": 1.0}
    assert ev.parse_extend("2") == dict.fromkeys(ev.DIMENSIONS, 2.0)
    assert ev.parse_extend(["omega=2.2", "M=1.5"]) == {
        "velocity": 1.0,
        "omega": 2.2,
        "plowed_mass": 1.5,
    }
    assert ev.parse_extend("v=1.2,omega=inf")["omega"] == math.inf
    for bad, match in (("0.5", ">= 1"), ("k=2", "v, omega and M"), ("omega=x", "number")):
        with pytest.raises(d.DesignError, match=match):
            ev.parse_extend(bad)


def _square_region():
    # runs at v 0.3 and 1.0, omega 1-10 rad/s at each, <M> 0.3-1.0 kg: a known region
    rows = pd.DataFrame(
        [(v, w, m) for v in (0.3, 1.0) for w in (1.0, 10.0) for m in (0.3, 1.0)],
        columns=["velocity", "omega", "plowed_mass"],
    )
    return lr.fitted_region(rows, ["imposed_flat"])


def test_a_run_beyond_the_fitted_runs_is_allowed_only_as_far_as_asked():
    reg = _square_region()
    inside = ev.DesignRegion(reg)
    out = inside.validity(0.5, 15.0, 0.5)  # omega 1.5x the highest fitted at that velocity
    assert not out["inside_campaign"] and out["omega"]["factor"] == pytest.approx(1.5)
    assert not inside.allows(out)
    assert inside.allows(inside.validity(0.5, 5.0, 0.5))
    assert ev.DesignRegion(reg, extend=ev.parse_extend("omega=1.6")).allows(out)
    assert not ev.DesignRegion(reg, extend=ev.parse_extend("omega=1.4")).allows(out)
    # below the lowest too, and each dimension by its own factor
    low = inside.validity(0.5, 5.0, 0.2)  # <M> 0.67x the lowest
    assert not ev.DesignRegion(reg, extend=ev.parse_extend("omega=10")).allows(low)
    assert ev.DesignRegion(reg, extend=ev.parse_extend("M=1.6")).allows(low)
    assert (
        "extended on request by <M> 1.6x"
        in ev.DesignRegion(reg, extend=ev.parse_extend("M=1.6")).describe()
    )


def test_a_campaign_without_fitted_runs_is_held_to_the_papers_design():
    runs = synthetic_runs(seed=1).assign(status="failed")
    r = ev.design_region(runs, FIT)
    assert r.source == "paper" and "paper's design" in r.describe()
    pd_ = paper_design()
    h = pd_[pd_["scene"] == "imposed_flat"]
    assert r.region.velocity == (h["velocity"].min(), h["velocity"].max())
    assert r.region.plowed_mass == (h["plowed_mass"].min(), h["plowed_mass"].max())


def test_the_runs_chosen_stay_inside_the_fitted_runs_unless_extended():
    p, region = _propose()
    prec = p["runs"][p["runs"]["role"] == "precision"]
    assert len(prec) == 9 and prec["inside_fitted"].all()
    assert prec["region_verdict"].eq("inside").all()
    # without a region, B0's design leaves the fitted runs (to the fastest velocity); inside
    # them it stays, at a price
    inside, _ = _propose("B0")
    free, _ = _propose("B0", extend="inf")
    assert inside["runs"]["inside_fitted"].all()
    assert not free["runs"]["inside_fitted"].any()
    assert free["runs"]["velocity_side"].eq("above").all()
    assert free["targets"]["B0"]["stderr_after"] <= inside["targets"]["B0"]["stderr_after"]
    # extended by 1.4: outside (v 1.6 m/s, 1.33x), but no dimension beyond 1.4x
    ext, _ = _propose("B0", extend="1.4")
    assert not ext["runs"]["inside_fitted"].all()
    er = ext["runs"][ext["runs"]["role"] == "precision"]
    for key in ev.DIMENSIONS:
        f = er[f"{key}_factor"].to_numpy(float)
        assert np.all((f <= 1.4 + 1e-9) & (f >= 1 / 1.4 - 1e-9))
    assert ext["region"].extrapolates and not region.extrapolates


def test_test_runs_stand_at_the_onset_and_the_candidates_reach_it():
    p, region = _propose()
    pt = p["onset"]
    assert pt["v_c"] == pytest.approx(d.target_value("v_c", TRUTH, 0.25))
    assert pt["plowed_mass"] == pytest.approx(0.25 / TRUTH["mu"])
    # the onset's omega is beyond 4 omega_c (the old candidates' ceiling) and above the fitted
    wc = (pt["v_c"] + TRUTH["v0"]) / math.sqrt(TRUTH["C0"] * pt["plowed_mass"])
    assert pt["omega_star"] / wc > 4
    assert not region.validity(pt["v_c"], pt["omega_star"], pt["plowed_mass"])["inside_campaign"]
    tests = p["runs"][p["runs"]["role"] == "test"]
    assert p["n_test"] == 3 == len(tests)  # a quarter of 12
    # the stencil's first feasible points, in its order (here 1.25 k* is not: its lift would
    # reach the sensors' range even at a fifth of the amplitude)
    names = [n for _, _, n in ev.ONSET_STENCIL]
    assert list(tests["test_point"]) == ["onset", "onset, k*/1.25", "onset, v_c/1.1"]
    assert "onset, 1.25 k*" not in set(p["candidates"]["test_point"])
    for r in tests.itertuples():
        fv, fk, _ = ev.ONSET_STENCIL[names.index(r.test_point)]
        assert r.velocity == round(pt["v_c"] * fv, 2)
        assert r.wavenumber == pytest.approx(pt["k_star"] * fk, rel=0.05)
    assert np.allclose(tests["plowed_mass"], round(pt["plowed_mass"], 2))
    # they are last, outside the fitted runs, and say so
    assert list(p["runs"]["role"]) == ["precision"] * 9 + ["test"] * 3
    assert (~tests["inside_fitted"]).all() and tests["omega_side"].eq("above").all()
    assert any("onset of v_c" in n and "outside the fitted runs" in n for n in p["notes"])


def test_the_runs_chosen_do_not_count_the_test_runs():
    p, _ = _propose(n_runs=12)
    q, _ = _propose(n_runs=9, n_test=0)
    cols = ["velocity", "plowed_mass", "omega"]
    prec = p["runs"][p["runs"]["role"] == "precision"][cols].reset_index(drop=True)
    pd.testing.assert_frame_equal(prec, q["runs"][cols])
    e, f = p["targets"]["v_c"], q["targets"]["v_c"]
    assert e["stderr_after_precision"] == pytest.approx(f["stderr_after"])
    assert e["stderr_after"] < e["stderr_after_precision"]
    # no target with an onset: no test runs, and asking for some is refused
    r, _ = _propose("v0")
    assert r["n_test"] == 0 and set(r["runs"]["role"]) == {"precision"}
    with pytest.raises(d.DesignError, match="onset"):
        _propose("v0", n_test=2)


def test_predicted_response_is_the_law_with_the_constants_covariance():
    _, F0 = _campaign()
    p, _ = _propose()
    r = p["runs"]
    w, v, M = (r[c].to_numpy(float) for c in ("omega", "velocity", "plowed_mass"))
    H = H_law(w, v, M, *(TRUTH[n] for n in ("B0", "C0", "v0", "P")))
    assert np.allclose(r["pred_re"], H.real) and np.allclose(r["pred_im"], H.imag)
    J = H_law_jacobian(w, v, M, *(TRUTH[n] for n in ("B0", "C0", "v0", "P")))
    cov = np.linalg.inv(F0)[:4, :4]
    sd = np.sqrt(np.einsum("ij,jk,ik->i", J, cov, J))
    n = len(r)
    assert np.allclose(r["pred_stderr_re"], sd[:n], rtol=1e-6)
    assert np.allclose(r["pred_stderr_im"], sd[n:], rtol=1e-6)
    assert np.allclose(r["run_stderr"], 0.15 * np.abs(H))


def test_a_lowered_amplitude_keeps_the_lift_within_the_sensors_range():
    p, _ = _propose()
    c = p["candidates"]
    scale = c["amplitude_scale"].to_numpy(float)
    assert np.all((scale >= ev.MIN_AMPLITUDE_SCALE) & (scale <= 1))
    low = c[scale < 1]
    assert len(low)  # the onset's runs are among them
    peak = d.force_peak(low, TRUTH, 0.15, amplitude=0.002 * low["amplitude_scale"].to_numpy())
    assert np.all(peak < d.lift_limit())
    assert np.all(d.force_peak(low, TRUTH, 0.15) >= d.lift_limit())


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The shipped example campaign analysed (the finding's campaign)."""
    from washfit.cli import main

    out = tmp_path_factory.mktemp("example") / "out"
    root = Path(__file__).resolve().parents[2]
    args = ["analyze", str(root / "synthetic_data" / "example_campaign"), "--out", str(out)]
    assert main([*args, "-q", "--no-report"]) == 0
    return out


def _design(example, tmp_path, *extra):
    from washfit.cli import main

    out = tmp_path / "next.toml"
    args = ["design", str(example), "--target", "v_c", "--plow-mass", "0.25", "--runs", "12"]
    assert main([*args, "--out", str(out), *extra]) == 0
    record = json.loads(out.with_suffix(".json").read_text())
    table = pd.read_csv(out.with_suffix(".csv"))
    return out, record, table


def test_example_design_stays_inside_its_fitted_runs_and_tests_the_onset(example, tmp_path, capsys):
    from washfit.simulate.config import load_config

    out, record, table = _design(example, tmp_path)
    text = capsys.readouterr().out
    stab = json.loads((example / "stability.json").read_text())
    region = lr.from_dict(stab["fitted_region"])
    prec = table[table["role"] == "precision"]
    assert len(prec) == 9 and prec["inside_fitted"].all()
    for r in prec.itertuples():  # stability.json's region says the same
        assert region.locate(r.velocity, r.omega, r.plowed_mass)["inside"]
    tests = table[table["role"] == "test"]
    assert len(tests) == 3 and not tests["inside_fitted"].any()
    assert "9 of the 9 runs chosen lie inside the fitted runs" in text
    assert "3 test runs at the onset" in text and "outside the fitted runs" in text
    assert not record["extrapolates"] and record["region"]["source"] == "campaign"
    assert record["region"]["fitted_region"]["velocity"] == stab["fitted_region"]["velocity"]
    assert record["reach"]["precision"]["n_outside"] == 0
    assert record["reach"]["test"]["omega"]["above"] == pytest.approx(tests["omega_factor"].max())
    runs = record["runs"]
    assert [r["role"] for r in runs] == list(table["role"])
    assert all(isinstance(r["campaign_validity"]["inside_campaign"], bool) for r in runs)
    assert list(table["run_id"]) == [r.run_id for r in load_config(out).runs]
    toml = out.read_text()
    assert toml.count("inside the runs the laws were fitted on") == 9
    assert toml.count("OUTSIDE the runs the laws were fitted on") == 3
    assert toml.count("a test run (onset") == 3


def test_example_design_extended_says_it_extrapolates_and_how_far(example, tmp_path, capsys):
    _, record, table = _design(example, tmp_path, "--extend", "2")
    text = capsys.readouterr().out
    prec = table[table["role"] == "precision"]
    assert record["extrapolates"] and record["region"]["extend"]["omega"] == 2.0
    assert "extended on request by v 2x, omega 2x, <M> 2x" in text
    assert "the design extrapolates" in text
    for key in ev.DIMENSIONS:
        assert prec[f"{key}_factor"].between(0.5 - 1e-9, 2 + 1e-9).all()
    assert (~prec["inside_fitted"]).any()
    _, record0, _ = _design(example, tmp_path, "--test-runs", "0")
    assert record0["n_test"] == 0 and {r["role"] for r in record0["runs"]} == {"precision"}


def test_report_next_runs_table_says_where_the_runs_go(example):
    from washfit.report.design_section import design_section
    from washfit.report.load import load_results

    nxt = design_section(load_results(example)).tables[-1]
    assert nxt.columns[-1] == "inside the fitted runs"
    rows = {r[0].split()[0]: r for r in nxt.rows}
    assert rows["v0"][-1] == "12 of 12 chosen inside the fitted runs"
    assert rows["v_c"][-1] == "9 of 9 chosen, 0 of 3 test runs inside the fitted runs"
    assert "test 3×" in rows["v_c"][-2] and "omega" in rows["v_c"][-2]
    assert "runs chosen inside the" in nxt.note
