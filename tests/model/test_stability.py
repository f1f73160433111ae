"""washfit.model.stability: sigma(k) at the extremes, k*, v_c in its domain, the paper's claims."""

import json

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from washfit.cli import main
from washfit.core.errors import StabilityError
from washfit.core.glossary import G, symbol
from washfit.model import stability as st

PAPER = dict(B0=560.0, C0=0.087, v0=0.10, chi=0.9, mu=0.56, rho=180.0)


# ---------------------------------------------------------------- sigma(k) at the extremes


@pytest.mark.parametrize("m,v", [(0.25, 1.2), (0.1, 0.3), (2.0, 2.0), (0.001, 0.2), (100.0, 5.0)])
def test_sigma_matches_high_precision_reference_over_all_k(sigma_decimal, m, v):
    ks = np.concatenate(
        [np.geomspace(1e-9, 1e-1, 9), np.geomspace(1, 125, 12), np.geomspace(1e3, 1e6, 4)]
    )
    got = st.growth_rate(ks, m, v, **PAPER)
    ref = np.array([sigma_decimal(k, m, v, **PAPER) for k in ks])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0)


def test_sigma_is_exactly_zero_at_k_zero_and_even():
    ms, vs = np.meshgrid([1e-3, 0.25, 100.0], [0.0, 1e-3, 0.8, 50.0])
    assert np.all(st.growth_rate(0.0, ms, vs, **PAPER) == 0.0)
    assert np.all(st.growth_rate(0.0, 0.25, 0.8, **{**PAPER, "chi": 1.0}) == 0.0)
    k = np.geomspace(1e-3, 1e3, 50)
    np.testing.assert_array_equal(
        st.growth_rate(-k, 0.25, 0.8, **PAPER), st.growth_rate(k, 0.25, 0.8, **PAPER)
    )


def test_naive_formula_loses_small_k_that_the_rewrite_keeps(sigma_decimal, sigma_naive):
    # The test would fail on eq. growth as written: its two logs cancel to rounding noise.
    k = 1e-7
    ref = sigma_decimal(k, 0.25, 1.2, **PAPER)
    naive = sigma_naive(k, 0.25, 1.2, **PAPER)
    assert abs(naive / ref - 1) > 1e-2
    assert abs(st.growth_rate(k, 0.25, 1.2, **PAPER) / ref - 1) < 1e-12


def test_sigma_large_k_finite_and_asymptotic(sigma_decimal):
    m, v = 0.25, 1.2
    chi = PAPER["chi"]
    gamma = PAPER["C0"] * G * PAPER["rho"] * chi / (v + PAPER["v0"]) ** 2
    ks = np.array([1e8, 1e20, 1e51, 1e103, 1e200, 1e300])
    s = st.growth_rate(ks, m, v, **PAPER)
    assert np.all(np.isfinite(s))
    # sigma -> ln(chi gamma / k) once k^3 dominates (relative corrections ~ beta / k^2).
    np.testing.assert_allclose(s, np.log(chi * gamma / ks), rtol=1e-12)
    np.testing.assert_allclose(
        st.growth_rate(1e6, m, v, **PAPER), sigma_decimal(1e6, m, v, **PAPER), rtol=1e-12
    )


@pytest.mark.parametrize("chi", [1.0, 1 - 1e-15, 1 - 1e-9, 1 - 1e-4, 1e-3, 1.2])
def test_sigma_chi_towards_one_and_beyond(sigma_decimal, chi):
    c = {**PAPER, "chi": chi}
    ks = np.array([1e-4, 0.5, 10, 31, 125])
    got = st.growth_rate(ks, 0.25, 1.2, **c)
    ref = np.array([sigma_decimal(k, 0.25, 1.2, **c) for k in ks])
    np.testing.assert_allclose(got, ref, rtol=1e-11, atol=1e-300)


@pytest.mark.parametrize("v", [1e-150, 1e-30, 1e-8, 1e-3])
def test_sigma_v_towards_zero(sigma_decimal, v):
    ks = np.array([1e-2, 10, 125, 1e4])
    got = st.growth_rate(ks, 0.25, v, **PAPER)
    ref = np.array([sigma_decimal(k, 0.25, v, **PAPER, digits=400) for k in ks])
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-300)
    assert np.all(st.growth_rate(ks, 0.25, 0.0, **PAPER) == 0.0)


def test_sigma_parameters_scaled_by_1e6(sigma_decimal):
    for f in (1e-6, 1e6):
        c = {**PAPER, "B0": PAPER["B0"] * f, "C0": PAPER["C0"] / f, "rho": PAPER["rho"] * f}
        ks = np.array([1e-3, 10, 100])
        ref = np.array([sigma_decimal(k, 0.25, 1.2, **c) for k in ks])
        np.testing.assert_allclose(st.growth_rate(ks, 0.25, 1.2, **c), ref, rtol=1e-11)


def test_v_plus_v0_towards_zero_gives_ln_chi():
    c = {**PAPER, "v0": -1.0}
    s = st.growth_rate(np.array([10.0, 100.0]), 0.25, 1.0 + 1e-12, **c)
    np.testing.assert_allclose(s, np.log(PAPER["chi"]), rtol=1e-6)
    with pytest.raises(StabilityError, match="v0"):
        st.growth_rate(10.0, 0.25, 1.0, **c)


@pytest.mark.parametrize(
    "bad,match",
    [
        (dict(plow_mass=-1.0), "plow_mass"),
        (dict(chi=0.0), "chi"),
        (dict(velocity=np.nan), "velocity"),
        (dict(k=np.inf), "k"),
        (dict(rho=-3.0), "rho"),
        (dict(mu=0.0), "mu"),
    ],
)
def test_sigma_rejects_bad_inputs(bad, match):
    kw = dict(k=10.0, plow_mass=0.25, velocity=1.0, **PAPER)
    kw.update(bad)
    with pytest.raises(StabilityError, match=match):
        st.growth_rate(**kw)


def test_sign_of_quadratic_is_sign_of_sigma():
    rng = np.random.default_rng(1)
    m = rng.uniform(0.05, 3, 400)
    v = rng.uniform(0.05, 3, 400)
    k = rng.uniform(0.5, 200, 400)
    a0, a1, a2 = st.instability_polynomial(m, v, **PAPER)
    E = a0 + a1 * k**2 + a2 * k**4
    s = st.growth_rate(k, m, v, **PAPER)
    assert np.array_equal(np.sign(E), np.sign(s))


# ---------------------------------------------------------------- fastest mode, track


def test_fastest_mode_against_dense_grid_and_track_quantisation():
    m = np.array([0.1, 0.25, 1.0])
    v = np.array([0.8, 1.2, 1.8])
    r = st.fastest_mode(m, v, **PAPER, track_length=5.0)
    for i in range(3):
        res = minimize_scalar(
            lambda k, i=i: -st.growth_rate(k, m[i], v[i], **PAPER),
            bounds=(10, 125),
            method="bounded",
            options={"xatol": 1e-12},
        )
        assert r["k_star"][i] == pytest.approx(res.x, rel=1e-6)
        assert r["sigma_star"][i] >= -res.fun - 1e-15
        kg = 2 * np.pi * np.arange(8, 100) / 5.0
        sg = st.growth_rate(kg, m[i], v[i], **PAPER)
        j = np.argmax(sg)
        assert r["k_star_track"][i] == pytest.approx(kg[j], rel=1e-14)
        assert r["j_track"][i] == j + 8
        assert r["sigma_track"][i] <= r["sigma_star"][i]
    # The contract's figure: k* ~ 30 m-1 at m = 0.25 kg, v = 1.2 m/s.
    assert r["k_star"][1] == pytest.approx(30.68, abs=0.05)


def test_fastest_mode_flags_the_range_edge():
    # The long-wave branch at v = 0.25 m/s peaks near k = 2.5 m-1: positive, outside the domain.
    free = st.fastest_mode(1.0, 0.25, **PAPER, k_range=(0.01, 125))
    assert (
        free["k_star"] == pytest.approx(2.484, abs=1e-3)
        and free["sigma_star"] > 0
        and not free["on_edge"]
    )
    r = st.fastest_mode(1.0, 0.25, **PAPER, k_range=(0.01, 2.0))
    assert r["on_edge"] and r["k_star"] == pytest.approx(2.0)
    inside = st.fastest_mode(1.0, 0.25, **PAPER)
    assert inside["sigma_star"] < 0 and not inside["on_edge"]


def test_track_modes_in_range():
    j, k = st.track_modes(5.0, (10, 125))
    assert j[0] == 8 and j[-1] == 99
    np.testing.assert_allclose(k, 2 * np.pi * j / 5.0)
    with pytest.raises(StabilityError, match="no track mode"):
        st.track_modes(5.0, (1.3, 1.2566))


# ---------------------------------------------------------------- critical velocity


def _vc_independent(m, lo=0.2, hi=2.0, klo=10, khi=125):
    """v_c from sigma itself: max over a fine k grid + optimiser, brentq in v."""

    def smax(v):
        kg = np.geomspace(klo, khi, 2001)
        s = st.growth_rate(kg, m, v, **PAPER)
        i = np.argmax(s)
        a, b = kg[max(i - 1, 0)], kg[min(i + 1, kg.size - 1)]
        res = minimize_scalar(
            lambda k: -st.growth_rate(k, m, v, **PAPER),
            bounds=(a, b),
            method="bounded",
            options={"xatol": 1e-12},
        )
        return max(-res.fun, s[i])

    vg = np.linspace(lo, hi, 40)
    f = np.array([smax(v) for v in vg])
    i = np.argmax(f > 0)
    return brentq(smax, vg[i - 1], vg[i], xtol=1e-14, rtol=1e-14)


def test_critical_velocity_matches_independent_route_to_1e6():
    ms = np.array([0.1, 0.25, 0.5, 1.0])
    r = st.critical_velocity(ms, **PAPER)
    assert list(r["status"]) == ["inside"] * 4
    for m, vc in zip(ms, r["v_c"]):
        assert vc == pytest.approx(_vc_independent(m), rel=1e-6)
        # max sigma changes sign at v_c
        kg = np.geomspace(10, 125, 4001)
        assert st.growth_rate(kg, m, vc * (1 - 1e-6), **PAPER).max() < 0
        assert st.growth_rate(kg, m, vc * (1 + 1e-5), **PAPER).max() > 0


def test_contract_values_of_v_c_and_the_2kg_extrapolation():
    r = st.critical_velocity([0.1, 0.25, 0.5, 1.0, 2.0], **PAPER, track_length=5.0)
    np.testing.assert_allclose(r["v_c"][:4], [0.6879, 0.9801, 1.2665, 1.6247], rtol=1e-4)
    # 2 kg: no instability below 2 m/s in k = 10-125 m-1
    assert r["status"][4] == "stable" and np.isnan(r["v_c"][4])
    e = st.critical_velocity(2.0, **PAPER, extrapolate=True)
    assert e["status"] == "extrapolated" and e["extrapolated"]
    assert e["v_c"] == pytest.approx(2.2095, rel=1e-4)
    # ... and the onset mode is pinned at k = 10: its free maximum (7.9 m-1) is outside the domain.
    assert (
        e["k_star_on_edge"]
        and e["k_star"] == pytest.approx(10.0)
        and e["k_star_free"] == pytest.approx(7.93, abs=0.01)
    )
    # Track modes: the best of k = 2 pi j / 5 m sets in at or just above the continuous v_c.
    assert np.all(r["v_c_track"][:4] >= r["v_c"][:4] * (1 - 1e-12))
    assert np.all(r["v_c_track"][:4] <= r["v_c"][:4] * 1.002)
    np.testing.assert_allclose(
        r["k_star_track"][:4] * 5.0 / (2 * np.pi),
        np.round(r["k_star_track"][:4] * 5.0 / (2 * np.pi)),
        atol=1e-9,
    )


def test_onset_wavenumber_is_where_sigma_touches_zero():
    r = st.critical_velocity(0.25, **PAPER)
    fm = st.fastest_mode(0.25, r["v_c"], **PAPER)
    assert fm["k_star"] == pytest.approx(r["k_star"], rel=1e-4)
    assert abs(fm["sigma_star"]) < 1e-9


def test_long_wave_branch_is_detected_not_allowed_to_decide_v_c():
    m = 1.0
    vlw = st.long_wave_velocity(m, **PAPER)
    assert float(vlw) == pytest.approx(0.5427, abs=1e-4)
    assert st.growth_rate(1e-3, m, vlw * 0.999, **PAPER) > 0
    assert st.growth_rate(1e-3, m, vlw * 1.001, **PAPER) < 0
    # Inside the default domain (k >= 10) v_c is unaffected ...
    assert st.critical_velocity(m, **PAPER)["v_c"] == pytest.approx(1.6247, rel=1e-4)
    # ... a domain reaching long waves is unstable at its lowest velocity: edge, not a v_c.
    r = st.critical_velocity(m, **PAPER, domain={"velocity": [0.2, 2.0], "wavenumber": [0.5, 125]})
    assert r["status"] == "edge" and r["on_edge"] and r["v_c"] == 0.2
    rep = st.stability_report({n: {"value": x} for n, x in PAPER.items()}, [m])
    od = {e["branch"]: e for e in rep["outside_domain"]}
    assert set(od) == {"long_wave", "short_wave", "low_velocity"}
    lw = od["long_wave"]
    assert lw["velocity_below"] == pytest.approx(0.5427, abs=1e-4) and lw["in_velocity_domain"]
    # grid resolution 2 %: the first stretch ends at the closed-form threshold
    assert lw["velocity_ranges"][0][1] == pytest.approx(0.5427, rel=0.02)
    # and the band that makes v_c reaches below k = 10 just above v_c
    assert 1.6247 < lw["velocity_ranges"][1][0] < 1.7
    assert (
        not od["short_wave"]["in_velocity_domain"] and not od["low_velocity"]["in_velocity_domain"]
    )
    assert od["low_velocity"]["velocity_range"][1] < 0.2
    assert rep["critical_velocity"][0]["v_c"] == pytest.approx(1.6247, rel=1e-4)


def test_configurable_domain_and_none_when_stable():
    r = st.critical_velocity(0.25, **PAPER, domain=st.Domain(velocity=(0.2, 0.9)))
    assert r["status"] == "stable" and np.isnan(r["v_c"])
    r = st.critical_velocity(0.25, **PAPER, domain={"velocity": [0.2, 0.9]}, extrapolate=True)
    assert r["status"] == "extrapolated" and r["v_c"] == pytest.approx(0.9801, rel=1e-4)
    with pytest.raises(StabilityError, match="velocity"):
        st.Domain(velocity=(2, 1))


def test_vectorised_over_constants_samples():
    B0 = np.array([500.0, 560.0, 620.0])
    r = st.critical_velocity(0.25, B0=B0, **{k: v for k, v in PAPER.items() if k != "B0"})
    for b, vc in zip(B0, r["v_c"]):
        assert vc == pytest.approx(
            float(st.critical_velocity(0.25, **{**PAPER, "B0": b})["v_c"]), rel=1e-12
        )
    # b destabilises at the onset mode (+2 beta k^2 in E beats -(1 - chi^2) beta^2): v_c falls
    # with B0.
    assert r["v_c"][0] > r["v_c"][1] > r["v_c"][2]


# ---------------------------------------------------------------- the paper's claims


def test_paper_power_law_and_jerk_wavelength():
    masses = np.geomspace(0.1, 2.0, 16)
    pl = st.power_law(masses, **PAPER)
    # Measured: 0.370 in the domain (m 0.1-1.46 kg; 1.7 and 2 kg have v_c > 2 m/s); the paper: 0.35.
    assert pl["exponent"] == pytest.approx(0.370, abs=0.005)
    assert abs(pl["exponent"] - 0.35) < 0.03
    assert pl["mass_range"][1] < 1.7
    assert {e["status"] for e in pl["masses_excluded"]} == {"extrapolated"}
    ple = st.power_law(masses, **PAPER, include_extrapolated=True)
    assert ple["mass_range"] == [0.1, 2.0] and ple["includes_extrapolated"]
    assert ple["exponent"] == pytest.approx(0.376, abs=0.005)
    # Not a pure power law: the local slope drifts, faster once k* is pinned at k = 10 m-1.
    assert 0.34 < pl["local_exponent"][0] < 0.36 and 0.40 < pl["local_exponent"][1] < 0.45
    lam = st.jerk_wavelength(0.25, 0.8, PAPER["chi"], PAPER["mu"], PAPER["rho"])
    assert lam == pytest.approx(0.41, abs=0.005)


# ---------------------------------------------------------------- uncertainty, report, CLI


def _constants(stderr=True, corr=None):
    sd = dict(B0=20.0, C0=0.004, v0=0.01, chi=0.02, mu=0.01, rho=6.0)
    c = {
        n: {"value": PAPER[n], "stderr": sd[n] if stderr else None, "unit": symbol(n).unit}
        for n in PAPER
    }
    c["P"] = {
        "value": PAPER["mu"] * G * PAPER["rho"] * PAPER["chi"],
        "stderr": 25.0,
        "unit": "N m-2",
    }
    if corr is not None:
        c["correlation"] = corr
    return c


def test_linear_and_sampled_uncertainty_agree_for_small_errors():
    pc = st.parse_constants(_constants())
    cov = pc["covariance"] * 0.01  # 10x smaller errors: linear regime
    fun = lambda **c: st.critical_velocity(
        np.array([[0.25, 1.0]]), **{k: np.asarray(v)[..., None] for k, v in c.items()}
    )["v_c"]
    u = st.propagate(fun, pc["basis"], pc["basis_values"], cov, n_samples=2000, seed=3)
    np.testing.assert_allclose(u["sampled"].ravel(), u["linear"].ravel(), rtol=0.06)
    # Only B0 uncertain: the linear error is |dv_c/dB0| sd(B0), the derivative from two solves.
    C = np.zeros((6, 6))
    C[0, 0] = 20.0**2
    u1 = st.propagate(fun, pc["basis"], pc["basis_values"], C, n_samples=10)
    d = (
        st.critical_velocity(0.25, **{**PAPER, "B0": 561.0})["v_c"]
        - st.critical_velocity(0.25, **{**PAPER, "B0": 559.0})["v_c"]
    ) / 2
    assert u1["linear"].ravel()[0] == pytest.approx(abs(d) * 20.0, rel=1e-4)


def test_report_format_and_correlations_in_P_basis(tmp_path):
    corr = {
        "names": ["B0", "C0", "v0", "P"],
        "matrix": [[1, 0.2, 0.1, 0.0], [0.2, 1, 0.9, 0.3], [0.1, 0.9, 1, 0.2], [0.0, 0.3, 0.2, 1]],
    }
    rep = st.stability_report(
        _constants(corr=corr), [0.1, 0.25, 0.5, 1.0, 2.0], velocities=[1.2], n_samples=200
    )
    assert rep["domain"] == {"velocity": [0.2, 2.0], "wavenumber": [10.0, 125.0]}
    assert rep["status"] == "ok"
    for e in rep["critical_velocity"]:
        for key in ("plow_mass", "v_c", "v_c_stderr", "k_star", "k_star_track", "extrapolated"):
            assert key in e
    e = {x["plow_mass"]: x for x in rep["critical_velocity"]}
    assert e[0.25]["v_c"] == pytest.approx(0.9801, rel=1e-4) and not e[0.25]["extrapolated"]
    assert 0 < e[0.25]["v_c_stderr"] < 0.3 and e[0.25]["v_c_stderr_sampled"] == pytest.approx(
        e[0.25]["v_c_stderr"], rel=0.25
    )
    assert e[2.0]["extrapolated"] and e[2.0]["v_c"] > 2.0 and e[2.0]["k_star_stderr"] is None
    pl = rep["power_law"]
    assert (
        pl["mass_range"] == [0.1, 1.0]
        and 0.35 < pl["exponent"] < 0.39
        and pl["exponent_stderr"] > 0
    )
    assert rep["fastest_modes"][1]["k_star"] == pytest.approx(30.68, abs=0.05)
    from washfit.core.atomic import write_json

    write_json(tmp_path / "s.json", rep)  # JSON-clean (no NaN, numpy types)
    assert (
        json.loads((tmp_path / "s.json").read_text())["critical_velocity"][1]["status"] == "inside"
    )


def test_report_with_null_constant_says_why():
    c = _constants()
    c["v0"] = None
    c["C0"] = {
        "value": None,
        "stderr": None,
        "unit": "m2 kg-1",
        "reason": "single velocity: v0 and C0 not separable",
    }
    rep = st.stability_report(c, [0.25, 0.5])
    assert rep["status"] == "undetermined"
    assert "v0" in rep["reason"] and "not separable" in rep["reason"]
    assert all(e["v_c"] is None and e["status"] == "undetermined" for e in rep["critical_velocity"])


def test_rho_from_P_when_rho_is_null():
    c = _constants()
    c["rho"] = None
    pc = st.parse_constants(c)
    assert pc["values"]["rho"] == pytest.approx(180.0, rel=1e-12) and not pc["missing"]


def test_cli_writes_stability_json(tmp_path, capsys):
    cf = tmp_path / "constants.json"
    cf.write_text(json.dumps(_constants()))
    out = tmp_path / "stability.json"
    rc = main(
        [
            "stability",
            "--constants",
            str(cf),
            "--plow-mass",
            "0.25",
            "0.5",
            "1",
            "--velocity",
            "1.2",
            "--out",
            str(out),
            "--samples",
            "50",
        ]
    )
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["critical_velocity"][0]["v_c"] == pytest.approx(0.9801, rel=1e-4)
    assert "v_c = 0.9801 m/s" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["stability", "--constants", str(bad), "--plow-mass", "1", "--out", str(out)]) == 1
    assert "bad.json" in capsys.readouterr().err


def test_fast_tier_correlation_without_P_and_null_entries():
    c = _constants(corr={"names": ["C0", "v0"], "matrix": [[1.0, 0.9], [0.9, 1.0]]})
    pc = st.parse_constants(c)
    assert pc["basis"] == st.CONSTANT_NAMES and pc["correlated"]
    i, j = st.CONSTANT_NAMES.index("C0"), st.CONSTANT_NAMES.index("v0")
    assert pc["covariance"][i, j] == pytest.approx(0.9 * 0.004 * 0.01)
    c2 = _constants(corr={"names": ["B0", "C0"], "matrix": [[1.0, None], [None, 1.0]]})
    pc2 = st.parse_constants(c2)
    assert pc2["covariance"][0, 1] == 0.0
    rep = st.stability_report(c2, [0.25], n_samples=50)
    assert rep["critical_velocity"][0]["v_c_stderr"] > 0


from hypothesis import given, settings
from hypothesis import strategies as hs

_pos = hs.floats(min_value=-6, max_value=6).map(lambda e: 10.0**e)


@settings(max_examples=300, deadline=None)
@given(
    k=_pos,
    m=_pos,
    v=_pos,
    B0=_pos,
    C0=_pos,
    chi=hs.floats(min_value=1e-3, max_value=1.0),
    rho=_pos,
    mu=hs.floats(min_value=0.05, max_value=2.0),
    v0=hs.floats(min_value=0.0, max_value=1.0),
)
def test_sigma_properties(sigma_decimal, k, m, v, B0, C0, chi, rho, mu, v0):
    c = dict(B0=B0, C0=C0, v0=v0, chi=chi, mu=mu, rho=rho)
    s = st.growth_rate(np.array([0.0, k, -k]), m, v, **c)
    assert s[0] == 0.0 and s[1] == s[2] and np.isfinite(s[1])
    a0, a1, a2 = st.instability_polynomial(m, v, **c)
    E = a0 + k * k * (a1 + a2 * k * k)
    # the sign of sigma is the sign of E wherever E is not lost to rounding
    scale = abs(a0) + abs(a1) * k * k + abs(a2) * k**4
    if abs(E) > 1e-10 * scale:
        assert np.sign(s[1]) == np.sign(E)
    # against the 80-digit reference wherever the parameters keep it cheap
    if 1e-3 < k < 1e4 and 1e-3 < v < 1e3 and 1e-3 < m < 1e3:
        ref = sigma_decimal(k, m, v, **c)
        assert s[1] == pytest.approx(ref, rel=1e-9, abs=1e-300)
