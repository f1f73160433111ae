"""Fixtures of the demodulation tests (washfit.demod).

``reference_noise_dft``: the lap-aware noise estimate of the fast tier as it was before issue 18
(sample-by-sample residual, one (2F, B) phasor product per block), the oracle of its block-moment
replacement (tests/demod/test_lockin_noise_bins.py). Frozen as washfit 0.1.0 computed it: its
constants are its own, not washfit's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

TWO_PI = 2.0 * math.pi
CHUNK = 1 << 18  # samples per channel per matrix product (washfit 0.1.0's piece size)


def reference_noise_dft(x, amp, demod, freqs):
    """(residual DFT at `freqs` (C, F), valid samples (C,)), as washfit 0.1.0 computed them.

    The residual's DFT at the noise bins uses the demodulator's block machinery: the record,
    reshaped into blocks of B samples, less the fitted sine (a rank-2 product of each block's
    rotated amplitude with cos/sin of the in-block phase) and its mean, times one precomputed
    (2F, B) [cos; -sin] phasor table (one real matrix product per cache-sized piece), each
    block's sums then rotated to its start. Exact for any frequency, with no N × F phasors.
    """
    c, n = x.shape
    bl, dt = demod.block, demod.dt
    d = demod.omega * dt  # the demodulator's phase step per sample, as it computes it
    freqs = np.asarray(freqs, dtype=float)
    nf = freqs.size
    amp = np.ravel(amp)
    j = np.arange(bl, dtype=float)
    ph = np.remainder(np.outer(j * dt, freqs), TWO_PI)
    # (2F, B) [cos; -sin] rows: (2F, B) @ (B, blocks) streams the data unpacked, as in
    # FastDemodulator (measured ~10x faster than (blocks, B) @ (B, 2F)).
    table = np.ascontiguousarray(np.concatenate([np.cos(ph), -np.sin(ph)], axis=1).T)
    sine = (np.cos(d * j), -np.sin(d * j))  # Re(A e^{idj}) = Re A sine[0] + Im A sine[1]
    nb = -(-n // bl)
    starts = bl * np.arange(nb)
    rot = np.exp(-1j * np.remainder(np.outer(starts * dt, freqs), TWO_PI))  # (nb, F)
    phase = np.exp(1j * np.remainder(d * starts + demod.omega * demod.t0, TWO_PI))
    rows = max(1, CHUNK // bl)  # blocks per cache-sized piece
    buf = np.empty((rows, bl))
    rdft = np.zeros((c, nf), dtype=complex)
    n_valid = np.zeros(c)

    def residual(ci, b0):
        """x - fitted sine over blocks [b0, b0 + rows), zero-padded past the end, in buf."""
        b1 = min(b0 + rows, nb)
        m = min(b1 * bl, n) - b0 * bl
        flat = buf[: b1 - b0].reshape(-1)
        ab = amp[ci] * phase[b0:b1]
        out = buf[: b1 - b0]
        np.multiply(ab.real[:, None], sine[0], out=out)
        out += ab.imag[:, None] * sine[1]
        np.subtract(x[ci, b0 * bl : b0 * bl + m], flat[:m], out=flat[:m])
        flat[m:] = 0.0
        return out, flat[:m]

    for ci in range(c):
        # The offset's normal equation: the LS offset is the mean of x minus the fitted sine.
        # It is taken out sample by sample (a first pass for the mean): at bins this close to
        # DFT bins the DFT of a constant is ill-conditioned (its closed form, _exp_sum, is off
        # by ~1e-5 relative on a 1M-sample record), so the offset must not reach the product.
        total = 0.0
        for b0 in range(0, nb, rows):
            _, live = residual(ci, b0)
            ok = np.isfinite(live)
            n_ok = int(ok.sum())
            n_valid[ci] += n_ok
            total += float(live.sum() if n_ok == live.size else live[ok].sum())
        off = total / n_valid[ci]
        for b0 in range(0, nb, rows):
            out, live = residual(ci, b0)
            live -= off
            bad = ~np.isfinite(live)
            if bad.any():
                live[bad] = 0.0
            s = table @ out.T  # (2F, blocks)
            rdft[ci] += np.einsum("fb,bf->f", s[:nf] + 1j * s[nf:], rot[b0 : b0 + rows])
    return rdft, n_valid


@pytest.fixture(scope="session", name="reference_noise_dft")
def reference_noise_dft_fixture():
    """``reference_noise_dft(x, amp, demod, freqs)`` -> (residual DFT at freqs (C, F), valid
    samples (C,)), as washfit 0.1.0 computed them (see :func:`reference_noise_dft`)."""
    return reference_noise_dft
