"""lmfit models of the lift-force transfer functions (model functions: :mod:`washfit.model.models`).

Each model fits the *flattened* form ``[real parts, imaginary parts]`` of a complex transfer
function with real per-component weights ``1/stderr``: lmfit 1.3 does not apply complex weights
per component, so washfit never hands it complex data.  The model functions they wrap stay in
:mod:`washfit.model.models` (plain numpy, no lmfit): lmfit records them by module and name in every
saved fit.
"""

from __future__ import annotations

import lmfit
import numpy as np

from washfit.core.docs import fill_doc
from washfit.model.models import (
    H_law_jacobian,
    _G_flat,
    _H_flat,
    _H_law_flat,
    flatten_complex,
    wls_H,
)

__all__ = ["GModel", "HLawModel", "HModel"]


def _as_complex_data(data):
    # guess() takes complex data or lmfit's flattened form; the solvers want it complex
    data = np.asarray(data)
    flat = flatten_complex(data) if np.iscomplexobj(data) else data.astype(float).ravel()
    n = flat.size // 2
    return flat[:n] + 1j * flat[n:]


class HModel(lmfit.Model):
    """lmfit model of one (⟨M⟩, v) group's H(ω), fitted in flattened form.

    Independent variables: ``omega`` [rad s-1] and ``v`` [m s-1].  Data: ``flatten_complex(H)``;
    weights: :func:`component_weights` of the per-component stderr.
    Parameters b [kg s-2], c [kg s-1], P [N m-2].
    """

    def __init__(self, **kwargs):
        kwargs.setdefault("independent_vars", ["omega", "v"])
        super().__init__(_H_flat, **kwargs)
        self.set_param_hint("b", value=100.0)
        self.set_param_hint("c", value=10.0)
        self.set_param_hint("P", value=900.0)

    @fill_doc
    def guess(self, data, omega, v, stderr=None, **kwargs):
        """Starting values from the closed-form weighted least squares.

        Parameters
        ----------
        data : array_like
            Complex H, or its flattened form. [N m-1]
        omega : array_like
            Frequencies. [rad s-1]
        v : float
            Velocity. [m s-1]
        stderr : array_like, optional
            Per-component standard error (unweighted when omitted). [N m-1]

        %(guess_returns)s
        """
        H = _as_complex_data(data)
        se = np.ones(H.size) if stderr is None else stderr
        sol = wls_H(omega, H, se, v)
        return self.make_params(b=sol["b"], c=sol["c"], P=sol["P"])


class GModel(lmfit.Model):
    """lmfit model of G(ω) on a rippled bed, in flattened form.

    Independent variables ``omega`` [rad s-1], ``v`` [m s-1]; parameters b [kg s-2], c [kg s-1],
    P [N m-2], chi [1] (chi is fixed by default: G alone cannot separate P from χ).
    """

    def __init__(self, **kwargs):
        kwargs.setdefault("independent_vars", ["omega", "v"])
        super().__init__(_G_flat, **kwargs)
        self.set_param_hint("b", value=100.0)
        self.set_param_hint("c", value=10.0)
        self.set_param_hint("P", value=900.0)
        self.set_param_hint("chi", value=0.9, vary=False, min=0.0)

    @fill_doc
    def guess(self, data, omega, v, chi=0.9, **kwargs):
        """Starting values by linear least squares of Re G = b, Im G = c ω − (P/χ) v/ω.

        Parameters
        ----------
        data : array_like
            Complex G or its flattened form. [N m-1]
        omega : array_like
            Frequencies. [rad s-1]
        v : float
            Velocity. [m s-1]
        chi : float
            Imprint ratio used to read P from P/χ. [1]

        %(guess_returns)s
        """
        G = _as_complex_data(data)
        # −G = −b + i (P' v/ω − c ω) with P' = P/χ: the H solver applies unchanged.
        sol = wls_H(omega, -G, np.ones(G.size), v)
        return self.make_params(b=sol["b"], c=sol["c"], P=sol["P"] * chi, chi=chi)


class HLawModel(lmfit.Model):
    """lmfit model of every H (and optionally G) run of a campaign with the laws, flattened.

    Independent variables ``omega`` [rad s-1], ``velocity`` [m s-1], ``plowed_mass`` [kg],
    ``is_g`` (bool per run, None for H only) and ``chi`` [1] (used by the G runs); lmfit's
    ``fit`` wants all five.  Parameters B0, C0, v0, P.  Fit it with
    ``fit_kws={"Dfun": HLawModel.dfun}`` to use the analytic Jacobian.
    """

    _names = ("B0", "C0", "v0", "P")

    def __init__(self, **kwargs):
        kwargs.setdefault("independent_vars", ["omega", "velocity", "plowed_mass", "is_g", "chi"])
        super().__init__(_H_law_flat, **kwargs)
        self.set_param_hint("B0", value=560.0)
        self.set_param_hint("C0", value=0.087)
        self.set_param_hint("v0", value=0.1)
        self.set_param_hint("P", value=890.0)

    @staticmethod
    def dfun(params, data, weights, omega, velocity, plowed_mass, is_g=None, chi=1.0, **kwargs):
        """Analytic Jacobian of lmfit's residual ``(data − model) · weights``.

        Parameters
        ----------
        params : lmfit.Parameters
            Current values.
        data, weights : numpy.ndarray
            As passed by lmfit.
        omega, velocity, plowed_mass : numpy.ndarray
            Independent variables. [rad s-1], [m s-1], [kg]
        is_g : numpy.ndarray of bool or None
            G runs.
        chi : float
            Imprint ratio of the G runs. [1]

        Returns
        -------
        numpy.ndarray, shape (2 n, n_varying)
        """
        vals = {k: params[k].value for k in HLawModel._names}
        jac = H_law_jacobian(omega, velocity, plowed_mass, **vals, is_g=is_g, chi=chi)
        cols = [i for i, k in enumerate(HLawModel._names) if params[k].vary and not params[k].expr]
        jac = -jac[:, cols]  # lmfit's Model residual is data - model
        if weights is not None:
            jac = jac * np.asarray(weights, dtype=float)[:, None]
        return jac
