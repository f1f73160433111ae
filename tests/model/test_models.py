"""Model functions and lmfit models of H and G: analytic values, Jacobians, weights, extremes."""

import lmfit
import numpy as np
import pytest

from washfit.core.errors import FitError
from washfit.laws.fitmodels import GModel, HLawModel, HModel
from washfit.model.models import (
    G_law,
    G_model,
    H_law,
    H_law_jacobian,
    H_model,
    component_weights,
    flatten_complex,
    wls_H,
)

B, C, P, V = 280.0, 60.0, 890.0, 0.5
THETA = dict(B0=560.0, C0=0.087, v0=0.10, P=890.0)


def test_H_model_is_real_and_minimal_at_omega_c():
    wc = np.sqrt(P * V / C)
    H = H_model(wc, B, C, P, V)
    assert H.imag == pytest.approx(0.0, abs=1e-9)
    assert H.real == -B
    w = np.linspace(0.3 * wc, 3 * wc, 2001)
    assert w[np.argmin(np.abs(H_model(w, B, C, P, V)))] == pytest.approx(wc, rel=2e-3)
    # arg H runs from pi/2 (low omega) to 3 pi/2 (high omega) through pi at omega_c
    psi = np.mod(np.angle(H_model(np.array([1e-3, 1e3]) * wc, B, C, P, V)), 2 * np.pi)
    np.testing.assert_allclose(psi, [np.pi / 2, 3 * np.pi / 2], atol=2e-3)


def test_G_model_matches_the_paper():
    w = np.array([0.7, 2.0, 9.0])
    G = G_model(w, B, C, P, 0.9, V)
    np.testing.assert_allclose(G.real, B)
    np.testing.assert_allclose(G.imag, C * w - P * V / (0.9 * w))
    # law forms agree with the per-group forms
    M = 0.58
    c = THETA["C0"] * M * THETA["P"] * V / (V + THETA["v0"]) ** 2
    np.testing.assert_allclose(
        H_law(w, V, M, **THETA), H_model(w, THETA["B0"] * V, c, THETA["P"], V)
    )
    np.testing.assert_allclose(
        G_law(w, V, M, 0.9, **THETA), G_model(w, THETA["B0"] * V, c, THETA["P"], 0.9, V)
    )


def test_law_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    w, v, M = rng.uniform(0.5, 8, 20), rng.uniform(0.2, 1.5, 20), rng.uniform(0.3, 1.5, 20)
    J = H_law_jacobian(w, v, M, **THETA)
    for j, name in enumerate(THETA):
        h = 1e-6 * THETA[name]
        up, dn = dict(THETA), dict(THETA)
        up[name] += h
        dn[name] -= h
        num = (flatten_complex(H_law(w, v, M, **up)) - flatten_complex(H_law(w, v, M, **dn))) / (
            2 * h
        )
        np.testing.assert_allclose(J[:, j], num, rtol=1e-6, atol=1e-9 * np.abs(num).max())


def _check_dfun(model, pars, data, wt, kw):
    # HLawModel.dfun against central differences of lmfit's own residual, column by column
    J = HLawModel.dfun(pars, data, wt, **kw)
    for j, name in enumerate(THETA):
        h = 1e-6 * THETA[name]
        pu, pd_ = pars.copy(), pars.copy()
        pu[name].value += h
        pd_[name].value -= h
        num = (model._residual(pu, data, wt, **kw) - model._residual(pd_, data, wt, **kw)) / (2 * h)
        np.testing.assert_allclose(J[:, j], num, rtol=1e-5, atol=1e-8 * np.abs(num).max())


def test_dfun_is_the_jacobian_of_lmfits_residual():
    # lmfit's Model residual is (data - model) * weights: the sign matters for convergence.
    rng = np.random.default_rng(4)
    n = 12
    w, v, M = rng.uniform(0.5, 8, n), rng.uniform(0.2, 1.5, n), rng.uniform(0.3, 1.5, n)
    data = flatten_complex(H_law(w, v, M, **THETA)) + rng.normal(0, 5, 2 * n)
    wt = component_weights(rng.uniform(1, 3, n))
    model = HLawModel()
    pars = model.make_params(**THETA)
    kw = dict(omega=w, velocity=v, plowed_mass=M)
    _check_dfun(model, pars, data, wt, kw)
    # mixed H and G runs
    is_g = np.arange(n) % 3 == 0
    kw_g = dict(kw, is_g=is_g, chi=0.9)
    data_g = flatten_complex(np.where(is_g, G_law(w, v, M, 0.9, **THETA), H_law(w, v, M, **THETA)))
    _check_dfun(model, pars, data_g, wt, kw_g)
    assert np.allclose(model._residual(pars, data_g, wt, **kw_g), 0)
    # with a fixed parameter, only the varying columns come back, in lmfit's order
    pars["v0"].vary = False
    assert HLawModel.dfun(pars, data, wt, **kw).shape == (2 * n, 3)


def test_hmodel_weights_are_per_component():
    # Different stderr per run: lmfit's chi-square must be sum(((data - model)/stderr)^2) over
    # real and imaginary parts, which the flattened residual gives and complex weights do not.
    w = np.array([1.0, 2.0, 4.0, 8.0])
    se = np.array([1.0, 2.0, 4.0, 8.0])
    H = H_model(w, B, C, P, V) + np.array([1 + 2j, -2 + 1j, 3 - 4j, -8 + 8j])
    model = HModel()
    pars = model.make_params(b=B, c=C, P=P)
    for p in pars.values():
        p.vary = False
    pars["b"].vary = True  # lmfit needs one varying parameter; b moves only Re
    res = model.fit(flatten_complex(H), pars, omega=w, v=V, weights=component_weights(se))
    Hb = H_model(w, res.params["b"].value, C, P, V)
    expect = np.sum(((H - Hb).real / se) ** 2 + ((H - Hb).imag / se) ** 2)
    assert res.chisqr == pytest.approx(expect, rel=1e-10)


def test_hmodel_guess_and_fit_agree_with_closed_form():
    rng = np.random.default_rng(5)
    w = np.geomspace(0.6, 16, 7)
    se = 0.15 * np.abs(H_model(w, B, C, P, V))
    H = H_model(w, B, C, P, V) + se * (rng.standard_normal(7) + 1j * rng.standard_normal(7))
    sol = wls_H(w, H, se, V)
    model = HModel()
    guess = model.guess(H, omega=w, v=V, stderr=se)
    res = model.fit(
        flatten_complex(H), guess, omega=w, v=V, weights=component_weights(se), scale_covar=False
    )
    for i, k in enumerate(("b", "c", "P")):
        assert res.params[k].value == pytest.approx(sol[k], rel=1e-7)
        assert res.params[k].stderr == pytest.approx(np.sqrt(sol["cov"][i, i]), rel=1e-5)
    assert res.chisqr == pytest.approx(sol["chisqr"], rel=1e-7)
    # the JSON record round-trips
    back = lmfit.model.ModelResult(HModel(), lmfit.Parameters()).loads(res.dumps())
    assert back.params["c"].value == pytest.approx(res.params["c"].value, rel=1e-12)


def test_gmodel_recovers_b_c_with_chi_fixed():
    w = np.geomspace(1.8, 16, 6)
    G = G_model(w, 840.0, 95.0, 890.0, 0.9, 1.5)
    model = GModel()
    pars = model.guess(G, omega=w, v=1.5, chi=0.9)
    res = model.fit(flatten_complex(G), pars, omega=w, v=1.5)
    assert res.params["b"].value == pytest.approx(840.0, rel=1e-9)
    assert res.params["c"].value == pytest.approx(95.0, rel=1e-9)
    assert res.params["P"].value == pytest.approx(890.0, rel=1e-9)
    assert not res.params["chi"].vary


def test_wls_stderr_calibrated_monte_carlo():
    # The closed-form covariance matches the scatter of the estimates (400 groups).
    rng = np.random.default_rng(6)
    w = np.geomspace(0.6, 16, 6)
    Ht = H_model(w, B, C, P, V)
    se = 0.15 * np.abs(Ht)
    z = []
    for _ in range(400):
        H = Ht + se * (rng.standard_normal(6) + 1j * rng.standard_normal(6))
        s = wls_H(w, H, se, V)
        z.append(
            [
                (s[k] - t) / np.sqrt(s["cov"][i, i])
                for i, (k, t) in enumerate((("b", B), ("c", C), ("P", P)))
            ]
        )
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    assert np.all((rms > 0.9) & (rms < 1.1)), rms


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_wls_scaled_units(scale):
    # H in other units (x 1e+-6): b, c, P scale exactly, no loss of precision.
    w = np.geomspace(0.6, 16, 6)
    H = H_model(w, B, C, P, V)
    se = 0.01 * np.abs(H)
    ref = wls_H(w, H, se, V)
    s = wls_H(w, H * scale, se * scale, V)
    for k in ("b", "c", "P"):
        assert s[k] == pytest.approx(ref[k] * scale, rel=1e-10)
    # frequencies in other units: omega -> omega s, c -> c / s, P -> P s
    s = wls_H(w * scale, H, se, V)
    assert s["c"] == pytest.approx(C / scale, rel=1e-9)
    assert s["P"] == pytest.approx(P * scale, rel=1e-9)


def test_wls_single_or_equal_frequencies_raise():
    H = H_model(np.array([2.0, 2.0, 2.0]), B, C, P, V)
    with pytest.raises(FitError, match="single frequency"):
        wls_H([2.0, 2.0, 2.0], H, [1.0, 1.0, 1.0], V)
    with pytest.raises(FitError, match="too close|single"):
        wls_H([2.0, 2.0 * (1 + 1e-15), 2.0 * (1 - 1e-15)], H, [1.0, 1.0, 1.0], V)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
def test_bad_stderr_raise(bad):
    w = np.array([1.0, 2.0, 3.0])
    with pytest.raises(FitError, match="H_stderr"):
        wls_H(w, H_model(w, B, C, P, V), [1.0, bad, 1.0], V)
    with pytest.raises(FitError, match="my_col"):
        component_weights([1.0, bad], "my_col")
