"""Lock-in demodulation: complex amplitudes at a known angular frequency, with honest errors.

A channel s(t) = Re(A e^{iωt}) + noise has the complex amplitude A (so A_y cos(ωt + φ) has
A = A_y e^{iφ}); t is the absolute time of the record (the ``time`` coordinate), in float64.
Every function takes one channel ``x[..., time]`` or many (leading dimensions are channels that
share the same sampling) and returns a :class:`LockinResult`.

Two tiers trade speed for accuracy:

``fast``
    The whole-period boxcar / single-bin DFT, computed as the IEEE 1057 three-parameter
    (offset, cos, sin) least-squares sine fit so that it stays exact for any ω and any number of
    samples (on whole periods the two coincide). The record is cut into blocks of ``B`` samples and
    one small matrix product with a precomputed phasor block gives every block's sums; the blocks
    are then rotated by their start phase (float64), so the estimate is exact, streamable in chunks
    (:class:`FastDemodulator`) and runs near memory speed. Its standard error comes from the
    scatter of the estimates of ``J`` consecutive segments (batch means), which measures the noise
    density *at ω* whatever its colour (each segment holds at least 1.5 periods; with fewer than
    four such segments, i.e. below six periods, it falls back to the white-noise formula and flags
    ``white_noise_stderr``).

``accurate``
    A least-squares sine fit with nuisance regressors chosen by an information criterion (BIC by
    default): a Legendre polynomial drift, harmonics of the lap frequency (phase from the lap
    pulses, i.e. ``2π x / L``) and harmonics of the excitation. Its covariance is the regression's
    unit covariance scaled by the residual (cross-)spectral density measured in the DFT bins next
    to ω, not by the white-noise variance.

Flags (strings in :attr:`LockinResult.flags`): ``few_periods`` (fewer than
:data:`FEW_PERIODS` periods), ``confounded_lap_harmonic`` (ω within the frequency resolution of a
lap harmonic: the harmonic is forced into the accurate model so the covariance shows it),
``near_nyquist`` (ω within the frequency resolution of Nyquist: its quadrature is poorly
determined, and the covariance shows it),
``unidentifiable`` (the excitation cannot be told apart from a nuisance term: amplitude NaN,
stderr inf), ``masked_samples`` (NaN samples left out), ``no_signal`` (a channel's SNR at ω is
below :data:`NO_SIGNAL_SNR`), ``white_noise_stderr`` (too few noise bins or segments: the
white-noise formula was used).
"""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np

from washfit.core.checks import positive_float
from washfit.core.docs import fill_doc
from washfit.core.errors import DemodulationError
from washfit.core.tiers import TIERS, resolve_tier

__all__ = [
    "FEW_PERIODS",
    "NO_SIGNAL_SNR",
    "TIERS",
    "FastDemodulator",
    "LockinResult",
    "crb_stderr",
    "demodulate",
    "demodulate_accurate",
    "demodulate_chunks",
    "demodulate_fast",
    "demodulate_xr",
    "lap_confusion",
    "refine_omega",
    "whole_period_samples",
]

#: Below this many periods a result is flagged ``few_periods``.
FEW_PERIODS = 4.0

#: A channel whose amplitude is below this many times its rms error is flagged ``no_signal``.
NO_SIGNAL_SNR = 3.0

_TWO_PI = 2.0 * math.pi
_CHUNK = 1 << 18  # samples per channel per matrix product: 2 MB, inside the 4 MB L2 cache
_DESIGN_CHUNK = 1 << 14  # samples per chunk of the accurate tier's design (~30 regressors)
# A run's accurate demodulations (lift/reference, then bed_behind/plow_height) share one clock,
# hence one design: up to this many bytes of it are kept from one to the next (per thread), so
# that the second demodulation does not build it again (same results), at the cost of holding
# the design in the worker's memory meanwhile. 256 MB holds 30 regressors of 1.1 M samples.
_DESIGN_KEEP_BYTES = 256 << 20
_LAST_DESIGN = threading.local()


@dataclasses.dataclass
class LockinResult:
    """Complex amplitudes of one or several channels at ω, with their errors.

    Attributes
    ----------
    amplitude : numpy.ndarray of complex
        A per channel, shape ``x.shape[:-1]``. [channel unit]
    stderr : numpy.ndarray
        Standard error per component (real and imaginary each). [channel unit]
    cov : numpy.ndarray of complex, shape (C, C)
        Circular covariance E[δA_c δA_d*] of the flattened channels. [channel unit ** 2]
    snr : numpy.ndarray
        |A| / sqrt(E|δA|²) per channel. [1]
    omega : float
        Angular frequency demodulated at. [rad s-1]
    n_periods : float
        Periods of ω in the samples used. [1]
    n_samples : int
        Samples used (whole periods, NaN excluded). [1]
    n_masked : int
        Samples left out because they were NaN (in any channel for the accurate tier). [1]
    tier : str
        ``"fast"`` or ``"accurate"``.
    flags : list of str
        See the module docstring.
    model : dict
        Terms used (offset, drift degree, lap and excitation harmonics), the criterion and its
        value, and how the noise was estimated.
    noise_dof : float
        Degrees of freedom ν of the noise estimate behind `cov`: ν s²/σ² ~ χ²_ν for the variance
        of any fixed combination of the channels' components (a ratio's too, to first order),
        2 per complex DFT bin of the residual density, 2 (J − 1) for J batch-means segments,
        n − p for the white-noise formula; inf when not estimated. [1]
    """

    amplitude: np.ndarray
    stderr: np.ndarray
    cov: np.ndarray
    snr: np.ndarray
    omega: float
    n_periods: float
    n_samples: int
    n_masked: int
    tier: str
    flags: list
    model: dict
    noise_dof: float = math.inf

    def __getitem__(self, i):
        """Amplitude, stderr of channel ``i`` (flat index) as a ``(complex, float)`` pair."""
        return complex(np.ravel(self.amplitude)[i]), float(np.ravel(self.stderr)[i])


# --------------------------------------------------------------------------------------------
# small numerical helpers


def _check_omega_dt(omega, dt):
    omega = float(omega)
    dt = positive_float(
        float(dt),
        "dt",
        DemodulationError,
        "sample interval dt must be a positive number, got {value!r}",
    )
    positive_float(
        omega,
        "omega",
        DemodulationError,
        "angular frequency omega must be a positive number, got {value!r}",
    )
    nyquist = math.pi / dt
    if omega >= nyquist:
        raise DemodulationError(
            f"omega = {omega:.6g} rad/s is at or above the Nyquist frequency {nyquist:.6g} rad/s "
            f"(sample rate {1 / dt:.6g} Hz): it cannot be demodulated"
        )
    return omega, dt


@fill_doc
def whole_period_samples(n_samples, omega, dt):
    """Number of samples that span the largest whole number of periods of ω.

    Parameters
    ----------
    n_samples : int
        Samples in the record. [1]
    %(omega_dt)s

    Returns
    -------
    n_use : int
        Samples to use, ``round(floor(periods) * 2π / (ω dt))``, at most `n_samples`. [1]
    n_periods : float
        Periods of ω in those `n_use` samples. [1]

    Raises
    ------
    DemodulationError
        When the record holds less than one period of ω.
    """
    omega, dt = _check_omega_dt(omega, dt)
    periods = n_samples * dt * omega / _TWO_PI
    whole = math.floor(periods + 1e-9)
    if whole < 1:
        raise DemodulationError(
            f"the record of {n_samples} samples ({n_samples * dt:.6g} s) holds {periods:.3g} "
            f"period(s) of omega = {omega:.6g} rad/s: at least one whole period is needed"
        )
    n_use = min(round(whole * _TWO_PI / (omega * dt)), int(n_samples))
    return n_use, n_use * dt * omega / _TWO_PI


def _exp_sum(phi, a, length):
    """Σ_{n=a}^{a+length-1} e^{i φ n}, in closed form without cancellation (arrays broadcast)."""
    phi = np.asarray(phi, dtype=float)
    # e^{iφn} only depends on φ mod 2π for integer n: reduce to (-π, π] so the Dirichlet kernel
    # below has no pole.
    phr = np.remainder(phi + math.pi, _TWO_PI) - math.pi
    length = np.asarray(length, dtype=float)
    dirichlet = length * np.sinc(length * phr / _TWO_PI) / np.sinc(phr / _TWO_PI)
    centre = np.asarray(a, dtype=float) + (length - 1.0) / 2.0
    return np.exp(1j * np.remainder(phr * centre, _TWO_PI)) * dirichlet


def _gram_3p(d, a, length):
    """Gram matrix of the regressors [1, cos θ, sin θ], θ = d n, over n in [a, a + length)."""
    e1 = _exp_sum(d, a, length)
    e2 = _exp_sum(2.0 * d, a, length)
    length = np.asarray(length, dtype=float)
    g = np.empty(np.shape(e1) + (3, 3))
    g[..., 0, 0] = length
    g[..., 0, 1] = g[..., 1, 0] = e1.real
    g[..., 0, 2] = g[..., 2, 0] = e1.imag
    g[..., 1, 1] = 0.5 * (length + e2.real)
    g[..., 2, 2] = 0.5 * (length - e2.real)
    g[..., 1, 2] = g[..., 2, 1] = 0.5 * e2.imag
    return g


def _normalized_cond(g):
    """Condition number of a Gram matrix after scaling its diagonal to one (inf if singular)."""
    d = np.sqrt(np.abs(np.diagonal(g, axis1=-2, axis2=-1)))
    if np.any(d == 0):
        return math.inf
    gn = g / d[..., :, None] / d[..., None, :]
    return float(np.max(np.linalg.cond(gn)))


def crb_stderr(noise_std, n_samples, omega=None, dt=None, psd=None):
    """Cramér–Rao bound of the per-component standard error of A at a known ω.

    For white noise of standard deviation σ the bound is σ (2 / N)^{1/2}; for coloured noise,
    give `psd`, the one-sided power spectral density at ω, and the white-equivalent variance
    σ² = psd / (2 dt) is used (the asymptotic bound of a sinusoid in Gaussian coloured noise).

    Parameters
    ----------
    noise_std : float or None
        Standard deviation of white noise. [channel unit]
    n_samples : int
        Samples in the record. [1]
    omega : float, optional
        Angular frequency (unused for white noise). [rad s-1]
    dt : float, optional
        Sample interval, needed with `psd`. [s]
    psd : float, optional
        One-sided noise power spectral density at ω. [channel unit ** 2 Hz-1]

    Returns
    -------
    float
        Bound of the per-component standard error. [channel unit]

    Raises
    ------
    ValueError
        When neither `noise_std` nor `psd` (with `dt`) is given.
    """
    if psd is not None:
        if dt is None:
            raise ValueError("crb_stderr: psd needs dt")
        var = float(psd) / (2.0 * float(dt))
    elif noise_std is not None:
        var = float(noise_std) ** 2
    else:
        raise ValueError("crb_stderr: give noise_std or psd")
    return math.sqrt(2.0 * var / float(n_samples))


#: Lap harmonics on each side of ω fitted by the accurate tier when the record resolves the lap
#: lines (two laps or more). [1]
NEAR_LAP_LINES = 2


def _as_channels(x):
    x = np.asarray(x)
    if x.ndim == 0:
        raise DemodulationError("demodulation needs an array of samples, got a scalar")
    if not (np.issubdtype(x.dtype, np.floating) or np.issubdtype(x.dtype, np.integer)):
        raise DemodulationError(f"samples must be real numbers, got dtype {x.dtype}")
    if x.size == 0:
        # reshape(-1, 0) cannot infer the channel count; and nothing to fit either way.
        raise DemodulationError(
            f"demodulation needs samples, got an empty record of shape {x.shape}"
        )
    lead = x.shape[:-1]
    return x.reshape(-1, x.shape[-1]), lead


def _finish(amp_rel, cov, omega, t0, lead, **kw):
    """Rotate to absolute time, derive stderr and SNR, and package a LockinResult."""
    rot = np.exp(-1j * np.remainder(omega * float(t0), _TWO_PI))
    return _package(amp_rel * rot, cov, omega, lead, **kw)


def _package(amp, cov, omega, lead, **kw):
    """stderr and SNR of absolute-time amplitudes with their covariance, as a LockinResult."""
    var = np.real(np.diagonal(cov)).copy()
    var[var < 0] = 0.0
    rms = np.sqrt(var)
    mag = np.abs(amp)
    with np.errstate(divide="ignore", invalid="ignore"):
        snr = np.where(rms > 0, mag / np.where(rms > 0, rms, 1.0), np.where(mag > 0, np.inf, 0.0))
    snr = np.where(np.isnan(amp), np.nan, snr)
    flags = kw.pop("flags")
    if np.any(snr[~np.isnan(snr)] < NO_SIGNAL_SNR):
        flags.append("no_signal")
    return LockinResult(
        amplitude=amp.reshape(lead),
        stderr=(rms / math.sqrt(2.0)).reshape(lead),
        cov=cov,
        snr=snr.reshape(lead),
        omega=omega,
        flags=sorted(set(flags)),
        **kw,
    )


# --------------------------------------------------------------------------------------------
# fast tier


@fill_doc
class FastDemodulator:
    """Streaming three-parameter sine fit (the ``fast`` tier) over whole periods.

    Feed the record in chunks of any length with :meth:`update`; memory is bounded by one chunk
    plus a few numbers per block. Samples past the first `n_use` are ignored.

    Parameters
    ----------
    %(omega_dt)s
    n_samples : int
        Samples the record will hold (to cut it to whole periods). [1]
    n_channels : int, default 1
        Channels per chunk (chunks are ``(n_channels, m)`` arrays, or 1-D for one channel). [1]
    %(t0)s
    %(whole_periods)s
    %(n_segments)s
    block : int, optional
        Block length of the matrix product (default: 4096, less for short records). [1]

    Raises
    ------
    DemodulationError
        When the record holds less than one period, or ω is at or above Nyquist.
    """

    def __init__(
        self,
        omega,
        dt,
        n_samples,
        n_channels=1,
        t0=0.0,
        whole_periods=True,
        n_segments=16,
        block=None,
    ):
        self.omega, self.dt = _check_omega_dt(omega, dt)
        if whole_periods:
            self.n_use, self.n_periods = whole_period_samples(n_samples, omega, dt)
        else:
            self.n_use = int(n_samples)
            self.n_periods = self.n_use * self.dt * self.omega / _TWO_PI
            if self.n_periods < 1:
                whole_period_samples(n_samples, omega, dt)  # raises the common message
        self.t0 = float(t0)
        self.n_channels = int(n_channels)
        if block is None:
            block = 4096
            while block > 16 and self.n_use < 64 * block:
                block //= 2
        self.block = int(block)
        # Each batch-means segment must hold well over a period for its own fit to be sound.
        self.n_segments = int(max(1, min(n_segments, math.floor(self.n_periods / 1.5))))
        self._d = self.omega * self.dt  # phase step per sample [rad]
        th = self._d * np.arange(self.block, dtype=float)
        self._phasor = np.stack([np.ones(self.block), np.cos(th), -np.sin(th)], axis=1)
        self._phasor_t = np.ascontiguousarray(self._phasor.T)
        self._colsum = self._phasor.sum(axis=0)
        self._starts, self._lengths, self._sums, self._sq = [], [], [], []
        self._nan_idx = [[] for _ in range(self.n_channels)]
        # Σx² (a second pass over each chunk) is only needed for the white-noise fallback.
        self._need_sq = self.n_segments < 4 or self.n_use <= _CHUNK
        self._ref = [None] * self.n_channels
        self.pos = 0

    def _piece_sums(self, row, ci, start):
        """Block sums [Σx', Σx' cos, -Σx' sin] (local phase) and Σx'² of one channel's piece.

        x' = x - ref, ref a provisional offset (mean of the channel's first finite samples):
        the offset's share of each block is removed from the sums with the phasor's own column
        sums, so that the float64 rounding of the block phases never multiplies a large offset
        (a 1e-9 sine on a 1e3 offset stays exact) and no extra pass over the data is needed.
        """
        m = row.shape[0]
        nb = m // self.block
        if self._ref[ci] is None:
            finite = row[np.isfinite(row)][:1024]
            self._ref[ci] = float(np.mean(finite, dtype=np.float64)) if finite.size else 0.0
        ref = self._ref[ci]
        if row.dtype != np.float64:
            row = row.astype(np.float64)  # one cache-sized chunk: float64 sums for float32 data
        parts, qs = [], []
        if nb:
            xb = row[: nb * self.block].reshape(nb, self.block)
            # One small matrix product per chunk, as (3, B) @ (B, nb): BLAS streams the block
            # without packing it, as it would have to for (nb, B) @ (B, 3).
            s = (self._phasor_t @ xb.T).T.copy()
            s -= ref * self._colsum
            if self._need_sq:
                xr = xb - ref
                q = np.einsum("bj,bj->b", xr, xr)
            else:
                q = np.zeros(nb)
            bad = ~np.isfinite(s[:, 0])
            for bi in np.flatnonzero(bad):
                s[bi], q[bi] = self._masked(xb[bi], self._phasor, ci, start + bi * self.block)
            parts.append(s)
            qs.append(q)
        tail = row[nb * self.block :]
        if tail.size:
            ph = self._phasor[: tail.size]
            tr = tail - ref
            s = tr @ ph
            q = tr @ tr if self._need_sq else 0.0
            if not np.isfinite(s[0]):
                s, q = self._masked(tail, ph, ci, start + nb * self.block)
            parts.append(s[None, :])
            qs.append(np.atleast_1d(q))
        return np.concatenate(parts), np.concatenate(qs)

    def _masked(self, row, ph, ci, start):
        if np.isinf(row).any():
            raise DemodulationError(
                f"channel {ci}: infinite sample at index {start + np.flatnonzero(np.isinf(row))[0]}"
            )
        nan = np.isnan(row)
        clean = np.where(nan, 0.0, row - self._ref[ci])
        self._nan_idx[ci].append(start + np.flatnonzero(nan))
        return clean @ ph, clean @ clean

    def update(self, chunk):
        """Add the next samples of the record.

        Parameters
        ----------
        chunk : array_like, shape (m,) or (n_channels, m)
            Samples, in the channel's unit. [channel unit]

        Raises
        ------
        DemodulationError
            When the chunk has the wrong number of channels or holds an infinite sample.
        """
        xs = np.asarray(chunk)
        if xs.ndim == 1:
            xs = xs[None, :]
        if xs.shape[0] != self.n_channels:
            raise DemodulationError(
                f"chunk has {xs.shape[0]} channel(s), the demodulator expects {self.n_channels}"
            )
        room = self.n_use - self.pos
        if room <= 0:
            return
        xs = xs[:, :room]
        m = xs.shape[1]
        # Narrower inputs are widened to float64 piece by piece: keep source + copy in cache.
        chunk_len = _CHUNK if xs.dtype.itemsize >= 8 else _CHUNK // 2
        step = max(self.block, (chunk_len // self.block) * self.block)
        starts = self.pos + np.arange(0, m, step)
        lengths = np.minimum(step, m - (starts - self.pos))
        bstarts, blens = [], []
        for a, ln in zip(starts, lengths):
            nb = ln // self.block
            bstarts.append(a + self.block * np.arange(nb + (ln % self.block > 0)))
            rest = [ln % self.block] if ln % self.block else []
            blens.append(np.r_[np.full(nb, self.block), rest])
        sums = np.empty((self.n_channels, sum(b.size for b in bstarts), 3))
        sq = np.empty(sums.shape[:2])
        for ci in range(self.n_channels):
            row = xs[ci]
            k = 0
            for a, ln in zip(starts, lengths):
                s, q = self._piece_sums(row[a - self.pos : a - self.pos + ln], ci, a)
                sums[ci, k : k + s.shape[0]] = s
                sq[ci, k : k + s.shape[0]] = q
                k += s.shape[0]
        self._starts.append(np.concatenate(bstarts).astype(np.int64))
        self._lengths.append(np.concatenate(blens).astype(np.int64))
        self._sums.append(sums)
        self._sq.append(sq)
        self.pos += m

    def result(self, lead=None):
        """Finish the fit.

        Parameters
        ----------
        lead : tuple, optional
            Shape of the channel dimensions of the result (default ``(n_channels,)``).

        Returns
        -------
        LockinResult
            The complex amplitude of each channel, its covariance and SNR.

        Raises
        ------
        DemodulationError
            When fewer samples than needed were given, ω is too close to Nyquist for the record's
            length, or a channel is all NaN.
        """
        if self.pos < self.n_use:
            raise DemodulationError(
                f"the demodulator was given {self.pos} samples, {self.n_use} are needed"
            )
        lead = (self.n_channels,) if lead is None else tuple(lead)
        starts = np.concatenate(self._starts)
        seg, seg_a, seg_b = self._segments(starts, np.concatenate(self._lengths))
        bvec, sqseg, gram, n_valid = self._segment_sums(starts, seg, seg_a, seg_b)
        n_masked = self._take_out_masked(gram, n_valid, starts, seg)
        flags = ["masked_samples"] if n_masked else []
        gtot = gram.sum(axis=1)  # (C, 3, 3)
        btot = bvec.sum(axis=1)  # (C, 3)
        if np.any(n_valid.sum(axis=1) < 3):
            raise DemodulationError("a channel has fewer than 3 valid (non-NaN) samples")
        cond = _normalized_cond(gtot)
        if not cond < 1e10:
            raise DemodulationError(
                f"omega = {self.omega:.6g} rad/s cannot be resolved from the offset and its own "
                f"quadrature in {self.n_use} samples (too close to Nyquist {math.pi / self.dt:.6g} "
                f"rad/s or too many NaN samples; condition number {cond:.3g})"
            )
        beta = np.linalg.solve(gtot, btot[..., None])[..., 0]  # (C, 3)
        amp_rel = beta[:, 1] - 1j * beta[:, 2]
        n_tot = n_valid.sum(axis=1)
        ginv = np.linalg.inv(gtot)
        tr = ginv[:, 1, 1] + ginv[:, 2, 2]
        self._tr = tr  # kept for the line-aware noise estimate of demodulate_fast
        model = {
            "terms": ["offset"],
            "drift_degree": 0,
            "lap_harmonics": [],
            "excitation_harmonics": [],
            "criterion": None,
            "block": self.block,
        }
        nseg = seg_a.size
        if nseg >= 4 and np.all(n_valid > 3) and _normalized_cond(gram) < 1e8:
            cov = _batch_means_cov(gram, bvec, n_valid, amp_rel, n_tot)
            model["noise"] = f"batch means over {nseg} segments"
            dof = 2.0 * (nseg - 1)  # J complex deviations about their mean
        else:
            flags.append("white_noise_stderr")
            cov = self._white_cov(sqseg, beta, btot, n_tot, tr, nseg)
            model["noise"] = "white-noise residual variance"
            dof = float(max(int(n_tot.min()) - 3, 1))
        if self.n_periods < FEW_PERIODS:
            flags.append("few_periods")
        if 2 * (math.pi / self.dt - self.omega) < _TWO_PI / (self.n_use * self.dt):
            flags.append("near_nyquist")
        return _finish(
            amp_rel,
            cov,
            self.omega,
            self.t0,
            lead,
            n_periods=self.n_periods,
            n_samples=int(n_tot.min()),
            n_masked=int(n_masked),
            tier="fast",
            flags=flags,
            model=model,
            noise_dof=dof,
        )

    def _segments(self, starts, lengths):
        """Batch-means segment of each block (consecutive blocks, cut by sample index).

        Returns the segment index per block and each segment's first and past-last sample.
        """
        nseg = self.n_segments
        seg = np.minimum((starts * nseg) // self.n_use, nseg - 1).astype(int)
        # Blocks are coarser than segments in short records: drop the empty ones.
        used, seg = np.unique(seg, return_inverse=True)
        nseg = used.size
        seg_a = np.full(nseg, np.iinfo(np.int64).max)
        seg_b = np.zeros(nseg, dtype=np.int64)
        np.minimum.at(seg_a, seg, starts)
        np.maximum.at(seg_b, seg, starts + lengths)
        return seg, seg_a, seg_b

    def _segment_sums(self, starts, seg, seg_a, seg_b):
        """Per channel and segment: the normal equations' right side, Σx'², Gram and samples."""
        sums = np.concatenate(self._sums, axis=1)  # (C, K, 3)
        sq = np.concatenate(self._sq, axis=1)  # (C, K)
        rot = np.exp(-1j * np.remainder(self._d * starts, _TWO_PI))
        z = (sums[:, :, 1] + 1j * sums[:, :, 2]) * rot  # Σ x e^{-iθ} per block, θ = d n
        c, nseg = self.n_channels, seg_a.size
        bvec = np.zeros((c, nseg, 3))
        for k, col in enumerate((sums[:, :, 0], z.real, -z.imag)):
            for ci in range(c):
                bvec[ci, :, k] = np.bincount(seg, weights=col[ci], minlength=nseg)
        sqseg = np.stack([np.bincount(seg, weights=sq[ci], minlength=nseg) for ci in range(c)])
        gram = np.broadcast_to(_gram_3p(self._d, seg_a, seg_b - seg_a), (c, nseg, 3, 3)).copy()
        n_valid = np.tile((seg_b - seg_a).astype(float), (c, 1))
        return bvec, sqseg, gram, n_valid

    def _take_out_masked(self, gram, n_valid, starts, seg):
        """Remove the NaN samples' regressor rows from each segment's Gram matrix and count.

        Returns the largest number of NaN samples of a channel.
        """
        n_masked = 0
        for ci in range(self.n_channels):
            if not self._nan_idx[ci]:
                continue
            idx = np.concatenate(self._nan_idx[ci])
            n_masked = max(n_masked, idx.size)
            th = np.remainder(self._d * idx, _TWO_PI)
            v = np.stack([np.ones(idx.size), np.cos(th), np.sin(th)], axis=1)
            order = np.argsort(starts, kind="stable")
            blk = order[np.searchsorted(starts[order], idx, side="right") - 1]
            sidx = seg[blk]  # the segment of the block that holds the sample
            outer = v[:, :, None] * v[:, None, :]
            for k in range(n_valid.shape[1]):
                sel = sidx == k
                if sel.any():
                    gram[ci, k] -= outer[sel].sum(axis=0)
                    n_valid[ci, k] -= sel.sum()
        return n_masked

    def _white_cov(self, sqseg, beta, btot, n_tot, tr, nseg):
        """White-noise covariance from the residual variance Σr² = Σx² − βᵀb of the LS fit."""
        if not self._need_sq:
            raise DemodulationError(
                f"the {nseg} segments of the error estimate cannot resolve omega = "
                f"{self.omega:.6g} rad/s from its alias (too close to Nyquist "
                f"{math.pi / self.dt:.6g} rad/s for segments of {self.n_use // nseg} samples): "
                "use the accurate tier or pass n_segments < 4"
            )
        rss = np.maximum(sqseg.sum(axis=1) - np.einsum("ck,ck->c", beta, btot), 0.0)
        sigma2 = rss / np.maximum(n_tot - 3, 1)
        # Residual cross-covariance is not kept by the stream: channels assumed independent.
        return np.diag(sigma2 * tr).astype(complex)


def _batch_means_cov(gram, bvec, n_valid, amp_rel, n_tot):
    """Circular covariance of the whole record's amplitudes from its segments' scatter."""
    bs = np.linalg.solve(gram, bvec[..., None])[..., 0]  # (C, J, 3)
    aseg = bs[:, :, 1] - 1j * bs[:, :, 2]
    dev = (aseg - amp_rel[:, None]) * np.sqrt(n_valid)  # unit-variance weights
    # Batch means: var of a segment's estimate × its samples = N × var of the whole.
    return (dev @ dev.conj().T) / (n_valid.shape[1] - 1) / np.sqrt(np.outer(n_tot, n_tot))


@fill_doc
def demodulate_fast(
    x,
    omega,
    dt,
    t0=0.0,
    whole_periods=True,
    n_segments=16,
    block=None,
    lap_omega=None,
    n_noise_bins=10,
):
    """Fast tier: whole-period three-parameter sine fit (≡ single-bin DFT) of each channel.

    Parameters
    ----------
    x : array_like, shape (..., N)
        Samples; leading dimensions are channels. NaN samples are left out. [channel unit]
    %(omega_dt)s
    %(t0)s
    %(whole_periods)s
    %(n_segments)s
    block : int, optional
        Block length of the matrix product. [1]
    lap_omega : float, optional
        Lap angular frequency 2π v / L. When the record holds two laps or more, the errors come
        from the residual's DFT bins next to ω with the lap lines left out
        (:func:`noise_frequencies`) instead of batch means: segments shorter than a lap would
        count a lap-periodic signal (the bed's roughness) as noise, which over the whole
        record does not reach ω. [rad s-1]
    n_noise_bins : int, default 10
        Bins on each side of ω for that estimate. [1]

    Returns
    -------
    LockinResult
        One complex amplitude per channel at ω, with its covariance and flags.

    Raises
    ------
    DemodulationError
        An empty record, fewer than one period, ω at or above Nyquist (or unresolvable from it),
        infinite samples.
    """
    xc, lead = _as_channels(x)
    demod = FastDemodulator(
        omega,
        dt,
        xc.shape[1],
        n_channels=xc.shape[0],
        t0=t0,
        whole_periods=whole_periods,
        n_segments=n_segments,
        block=block,
    )
    demod.update(xc)
    res = demod.result(lead)
    n_use = demod.n_use
    if lap_omega is None or not lap_omega >= 2.0 * _TWO_PI / (n_use * demod.dt):
        return res
    freqs = noise_frequencies(demod.omega, demod.dt, n_use, (), n_noise_bins, lap_omega)
    if freqs.size < 4:
        return res
    return _fast_line_aware(xc[:, :n_use], res, demod, freqs, lead)


def _fast_line_aware(x, res, demod, freqs, lead):
    """The fast fit's result with its covariance from the residual density at `freqs`."""
    amp = np.ravel(res.amplitude)
    rdft, n_valid = _noise_bin_dft(x, amp, demod, np.asarray(freqs, dtype=float))
    nf = rdft.shape[1]
    tr = demod._tr
    dens = (rdft @ rdft.conj().T) / nf / np.sqrt(np.outer(n_valid, n_valid))
    cov = np.sqrt(np.outer(tr, tr)) * dens
    model = dict(
        res.model, noise=f"residual density in {nf} bins next to omega (lap lines left out)"
    )
    flags = [f for f in res.flags if f not in ("no_signal", "white_noise_stderr")]
    return _package(
        amp,
        cov,
        res.omega,
        lead,
        n_periods=res.n_periods,
        n_samples=res.n_samples,
        n_masked=res.n_masked,
        tier="fast",
        flags=flags,
        model=model,
        noise_dof=2.0 * nf,
    )


#: Longest block of the noise-bin DFT; its (2(P+1), B) table stays in the L1/L2 cache. [1]
_LINE_BLOCK = 2048
#: Truncation allowed in the Taylor series of each bin's in-block phasor (relative). [1]
_TAYLOR_TOL = 1e-14
_TAYLOR_MAX = 16


def _taylor_blocks(n, dt, dmax, n_freqs):
    """Block length B and order P of the noise-bin DFT, the cheapest with a cut series.

    (δ_max dt (B-1)/2)^(P+1)/(P+1)! <= _TAYLOR_TOL; the cost counted is the data's product,
    2(P+1) per sample, and the per-block work on every bin, counted as 400 per bin and block in
    the same unit (a short record needs few long blocks of high order).
    """
    best = None
    bl = 1
    while bl <= max(1, min(_LINE_BLOCK, n)):
        theta = dmax * dt * (bl - 1) / 2.0
        p = next(
            (
                p
                for p in range(1, _TAYLOR_MAX + 1)
                if theta ** (p + 1) / math.factorial(p + 1) <= _TAYLOR_TOL
            ),
            None,
        )
        if p is not None:
            cost = n * 2 * (p + 1) + -(-n // bl) * 400 * n_freqs
            if best is None or cost < best[0]:
                best = (cost, bl, p)
        bl *= 2
    return best[1], best[2]


class _BinMoments:
    """Block moments of the noise-bin DFT: Σ_n r_n e^{-iω_f n dt} without N × F phasors.

    Every bin ω_f = ω + δ_f lies a few resolutions from ω. In a block of B samples centred on
    c_k (n = c_k + u, v = u / ((B-1)/2)), e^{-iω_f n dt} = e^{-iω_f c_k dt} e^{-iω u dt}
    Σ_q (-iδ_f (B-1)/2 dt)^q v^q / q!, the series cut where it is below 1e-14 relative
    (:data:`_TAYLOR_TOL`). The data enter only through the P+1 moments Σ_u x e^{-iωu dt} v^q
    of each block and its sum, one small matrix product ((blocks, B) @ (B, 2(P+1) + 1),
    streamed in cache-sized chunks); the fitted sine and the offset, whose moments are the same
    in every full block up to its phase, are taken out of the moments in closed form, never
    sample by sample. It stands for the (2F, B) phasor product of the sample-by-sample residual:
    the same sums, with the data read once per block instead of once per bin.
    """

    def __init__(self, n, dt, omega, t0, freqs):
        self.n, self.dt, self.omega, self.t0, self.freqs = n, dt, omega, t0, freqs
        self.d = omega * dt
        delta = freqs - omega
        self.bl, p = _taylor_blocks(n, dt, float(np.abs(delta).max()), freqs.size)
        self.nb = -(-n // self.bl)  # the last block may be partial
        self.half = half = (self.bl - 1) / 2.0
        u = np.arange(self.bl) - half
        self.vq = (u / half if half else np.zeros(1))[None, :] ** np.arange(p + 1)[:, None]
        self.e1 = np.exp(-1j * self.d * u)
        # (B, 2(P+1) + 1): the moments' real and imaginary rows and a row of ones, whose
        # product is each block's sum (one pass fewer over the block than a separate sum), in
        # the order (blocks, B) @ (B, 2P+3).
        self.table = np.ascontiguousarray(
            np.concatenate(
                [self.vq * self.e1.real, self.vq * self.e1.imag, np.ones((1, self.bl))]
            ).T
        )
        fact = np.array([math.factorial(q) for q in range(p + 1)], dtype=float)
        self.coef = (-1j * delta[:, None] * half * dt) ** np.arange(p + 1) / fact  # (F, P+1)
        # e^{-iω_f c_k dt} as e^{-iω c_k dt} e^{-iδ_f c_k dt}: the data and the fitted sine
        # (e^{iω c_k dt}, as FastDemodulator phases it) share one rounding of the large phase.
        gd = _exact_phasors(self.d, self.bl * np.arange(self.nb) + half)
        self.rot = np.conj(gd) * _block_phasors(-delta * dt, self.bl, half, self.nb)  # (F, nb)
        self.g = gd * np.exp(1j * np.remainder(omega * t0, _TWO_PI))  # e^{i(ω c_k dt + ω t0)}

    def model_moments(self, length):
        """Σ_u v^q, Σ_u v^q e^{-iωu dt}, Σ_u v^q e^{-2iωu dt} over a block's first `length`."""
        vq, e1 = self.vq[:, :length], self.e1[:length]
        return vq.sum(axis=1), (vq * e1).sum(axis=1), (vq * e1 * e1).sum(axis=1)

    def sine(self, amp, idx):
        """The fitted sine Re(A e^{i(ω n dt + ω t0)}) at sample indices `idx`."""
        return np.real(
            amp * np.exp(1j * np.remainder(self.d * idx + self.omega * self.t0, _TWO_PI))
        )

    def direct(self, r, idx):
        """Σ r_n e^{-iω_f n dt} over the samples `idx`, sample by sample (the NaN samples)."""
        return np.exp(-1j * np.remainder(np.outer(self.freqs, idx * self.dt), _TWO_PI)) @ r

    def moments(self, row, ref):
        """Block moments of row - ref (NaN samples as 0), Σ(row - ref), NaN sample indices."""
        bl, nb, n = self.bl, self.nb, self.n
        mom = np.empty((nb, self.table.shape[1]))  # the last column: the block sums
        masked = []
        rows = max(1, _CHUNK // bl)
        for b0 in range(0, nb, rows):
            b1 = min(nb, b0 + rows)
            # ref out sample by sample (in cache): a large offset never meets the phasors.
            xb = np.subtract(row[b0 * bl : min(n, b1 * bl)], ref, dtype=np.float64)
            if xb.size < (b1 - b0) * bl:  # the partial last block, zero-padded
                xb = np.concatenate([xb, np.zeros((b1 - b0) * bl - xb.size)])
            xb = xb.reshape(-1, bl)
            m = np.matmul(xb, self.table, out=mom[b0:b1])
            bad = np.flatnonzero(~np.isfinite(m[:, -1]))
            if bad.size:
                sub = xb[bad]
                nan = np.isnan(sub)
                sub[nan] = 0.0
                m[bad] = sub @ self.table
                masked.append((((b0 + bad) * bl)[:, None] + np.arange(bl))[nan])
        total = float(mom[:, -1].sum())
        return (
            mom[:, :-1].T,
            total,
            np.concatenate(masked).astype(float) if masked else np.zeros(0),
        )

    def channel(self, row, amp, ref):
        """(R_f, valid samples) of one channel: r = row - fitted sine - offset, 0 at NaN."""
        p1 = self.vq.shape[0]
        mom, total, masked = self.moments(row, ref)
        m0, m1, m2 = self.model_moments(self.bl)
        t0, t1, t2 = self.model_moments(self.n - (self.nb - 1) * self.bl)  # the last block's
        n_ok = self.n - masked.size
        ag = amp * self.g
        # The offset's normal equation: the mean of x - sine over the valid samples.
        s_valid = (
            np.real(ag[:-1].sum() * np.conj(m1[0]) + ag[-1] * np.conj(t1[0]))
            - self.sine(amp, masked).sum()
        )
        off = (total - s_valid) / n_ok  # relative to ref
        mr = mom[:p1] + 1j * mom[p1:]
        mr[:, :-1] -= (
            np.outer(0.5 * m0, ag[:-1]) + np.outer(0.5 * m2, np.conj(ag[:-1])) + off * m1[:, None]
        )
        mr[:, -1] -= 0.5 * (t0 * ag[-1] + t2 * np.conj(ag[-1])) + off * t1
        rdft = np.einsum("fk,fk->f", self.rot, self.coef @ mr)
        # The closed form took sine + offset out of the NaN samples too: put it back.
        return rdft + self.direct(self.sine(amp, masked) + off, masked), n_ok


def _exact_phasors(step, idx):
    """e^{i step idx} to a few ulp for idx up to 2^27 (integers or half-integers).

    step = hi + lo with hi on 25 bits, so that hi · idx is exact and cos/sin reduce it exactly;
    lo · idx is small. A rounded step · idx would be off by ~1e-16 |step · idx| rad, which at
    2M samples moves the fitted sine's leakage into the noise bins by 1e-10 relative.
    """
    _, e = math.frexp(step)
    hi = math.ldexp(round(math.ldexp(step, 25 - e)), e - 25)
    return np.exp(1j * (hi * idx)) * np.exp(1j * ((step - hi) * idx))


def _block_phasors(step, bl, half, nb):
    """e^{i step (k B + half)} for k < nb, (len(step), nb), from two small tables of exps."""
    q = 64
    nq = -(-nb // q)
    coarse = np.exp(1j * np.remainder(np.outer(step, (q * bl) * np.arange(nq) + half), _TWO_PI))
    fine = np.exp(1j * np.remainder(np.outer(step, bl * np.arange(q)), _TWO_PI))
    return (coarse[:, :, None] * fine[:, None, :]).reshape(len(step), nq * q)[:, :nb]


def _noise_bin_dft(x, amp, demod, freqs):
    """Residual DFT at `freqs` per channel, (C, F), and each channel's valid samples, (C,)."""
    c, n = x.shape
    if freqs.size == 0:
        return np.zeros((c, 0), dtype=complex), np.full(c, float(n))
    bins = _BinMoments(n, demod.dt, demod.omega, demod.t0, freqs)
    rdft = np.empty((c, freqs.size), dtype=complex)
    n_valid = np.empty(c)
    for ci in range(c):
        ref = demod._ref[ci] if demod._ref[ci] is not None else 0.0
        rdft[ci], n_valid[ci] = bins.channel(x[ci], amp[ci], ref)
    return rdft, n_valid


@fill_doc
def demodulate_chunks(chunks, omega, dt, n_samples, n_channels=1, t0=0.0, **kwargs):
    """Fast tier over a record given as an iterable of chunks (bounded memory).

    Parameters
    ----------
    chunks : iterable of array_like
        Consecutive pieces of the record, each ``(m,)`` or ``(n_channels, m)``. [channel unit]
    %(omega_dt)s
    n_samples : int
        Total samples the chunks hold. [1]
    n_channels : int, default 1
        Channels per chunk. [1]
    %(t0)s
    **kwargs
        Passed to :class:`FastDemodulator`.

    Returns
    -------
    LockinResult
        As :func:`demodulate_fast` gives for the whole record.

    Raises
    ------
    DemodulationError
        As :class:`FastDemodulator`.
    """
    demod = FastDemodulator(omega, dt, n_samples, n_channels=n_channels, t0=t0, **kwargs)
    for chunk in chunks:
        demod.update(chunk)
        if demod.pos >= demod.n_use:
            break
    return demod.result()


# --------------------------------------------------------------------------------------------
# accurate tier


class _Design:
    """Candidate regressors as a function of sample index, built chunk by chunk."""

    def __init__(self, n_use, d, lap_phase, max_drift, lap_js, harm_hs):
        self.n_use = n_use
        self.d = d
        self.lap_phase = lap_phase
        self.columns = [("offset", 0), ("cos", 1), ("sin", 1)]
        self.groups = {}
        for deg in range(1, max_drift + 1):
            self.groups[("drift", deg)] = [len(self.columns)]
            self.columns.append(("drift", deg))
        for j in lap_js:
            self.groups[("lap", j)] = [len(self.columns), len(self.columns) + 1]
            self.columns += [("lap_cos", j), ("lap_sin", j)]
        for h in harm_hs:
            self.groups[("harm", h)] = [len(self.columns), len(self.columns) + 1]
            self.columns += [("harm_cos", h), ("harm_sin", h)]
        self.max_drift = max_drift
        self._chunks = {}
        self._keep_all = False
        self._grams = []
        self._lap_copy = None  # what same_as compares (the caller may change its array later)

    def same_as(self, other):
        """True when `other` has the same regressors at every sample (same values, bit for bit)."""
        mine = self._lap_copy if self._lap_copy is not None else self.lap_phase
        return (
            self.n_use == other.n_use
            and self.d == other.d
            and self.columns == other.columns
            and self.max_drift == other.max_drift
            and (mine is None) == (other.lap_phase is None)
            and (mine is None or np.array_equal(mine, other.lap_phase, equal_nan=True))
        )

    def gram(self, valid):
        """The Gram matrix over the `valid` samples kept by :meth:`keep_gram`, or None."""
        return next((g for v, g in self._grams if np.array_equal(v, valid)), None)

    def keep_gram(self, valid, gram):
        """Keep `gram` (over `valid`) for a later demodulation on this design (two at most)."""
        self._grams = [*self._grams[-1:], (valid.copy(), gram)]

    def chunk(self, a, b):
        """Design rows for samples [a, b): an (b - a, p) view of a row-major (p, b - a) array."""
        got = self._chunks.get((a, b))
        if got is not None:
            return got
        n = np.arange(a, b, dtype=float)
        th = np.remainder(self.d * n, _TWO_PI)
        out = np.empty((len(self.columns), b - a))  # one contiguous row per regressor
        out[0] = 1.0
        z = np.exp(1j * th)
        out[1] = z.real
        out[2] = z.imag
        if self.max_drift:
            u = 2.0 * n / max(self.n_use - 1, 1) - 1.0
            # Legendre recurrence, row by row.
            p0, p1 = np.ones_like(u), u
            out[3] = u
            for deg in range(2, self.max_drift + 1):
                p0, p1 = p1, ((2 * deg - 1) * u * p1 - (deg - 1) * p0) / deg
                out[2 + deg] = p1
        # Harmonics by repeated multiplication of e^{iθ}: one exp per base, not one per column.
        for prefix, base in (("lap", self.lap_phase), ("harm", None)):
            where = {j: k for k, (name, j) in enumerate(self.columns) if name == f"{prefix}_cos"}
            if not where:
                continue
            zb = z if base is None else np.exp(1j * base[a:b])
            p = np.ones(b - a, dtype=complex)
            for j in range(1, max(where) + 1):
                p *= zb
                if j in where:
                    out[where[j]] = p.real
                    out[where[j] + 1] = p.imag
        out = out.T
        if self._keep_all:
            self._chunks[(a, b)] = out
        elif self.n_use <= _DESIGN_CHUNK:
            self._chunks = {(a, b): out}
        return out


def _shared_design(design):
    """The previous demodulation's design (with the rows and Gram matrices it built) when the same.

    Bit-identical to building `design` anew: the same rows, chunked the same way, the same sums.
    The rows are kept up to :data:`_DESIGN_KEEP_BYTES` (a larger design is rebuilt chunk by
    chunk at each pass, as before); its Gram matrices always.
    """
    last = getattr(_LAST_DESIGN, "design", None)
    if last is not None and last.same_as(design):
        return last
    if design.lap_phase is not None:
        design._lap_copy = design.lap_phase.copy()
    design._keep_all = design.n_use * len(design.columns) * 8 <= _DESIGN_KEEP_BYTES
    _LAST_DESIGN.design = design
    return design


def noise_frequencies(omega, dt, n_samples, fitted=(), n_bins=10, lap_omega=None):
    """The DFT bins next to ω whose residual gives the noise density at ω.

    Bins ω ± m·2π/(N dt), m >= 2, inside (0, Nyquist), at least a resolution away from every
    fitted frequency and, when `lap_omega` is given, from every lap harmonic: over two laps or
    more a lap-periodic signal (e.g. the bed's roughness under a telemeter) is a comb of lines
    that, over the record, does not reach ω, so it is not noise there.

    Parameters
    ----------
    omega : float
        Angular frequency of the signal. [rad s-1]
    dt : float
        Sample interval. [s]
    n_samples : int
        Samples of the record (its resolution is 2π/(N dt)). [1]
    fitted : sequence of float
        Frequencies fitted as nuisance terms. [rad s-1]
    n_bins : int
        Bins wanted on each side. [1]
    lap_omega : float, optional
        Lap angular frequency, to leave the lap lines out. [rad s-1]

    Returns
    -------
    numpy.ndarray
        The bins' angular frequencies. [rad s-1]
    """
    nyq = math.pi / dt
    res = _TWO_PI / (n_samples * dt)
    near = res * (1.0 - 1e-9)
    fitted = [0.0, nyq] + list(fitted)
    freqs = []
    for side in (1, -1):
        m, got = 2, 0
        while got < n_bins and m < 10 * n_bins + 10:
            w = omega + side * m * res
            m += 1
            if not (res < w < nyq - res):
                continue
            # "A resolution away" with a relative tolerance: snapped records put bins exactly
            # one resolution from a lap line, where rounding would otherwise decide.
            if min(abs(w - f) for f in fitted) < near:
                continue
            if lap_omega and abs(w / lap_omega - round(w / lap_omega)) * lap_omega < near:
                continue
            freqs.append(w)
            got += 1
    return np.array(freqs)


def _phasors(a, b, dt, freqs):
    """exp(-i ω_f dt n) for n in [a, b), by a product of two small tables (no N × F exps)."""
    q = 64
    m = b - a
    nq = -(-m // q)
    coarse = np.exp(-1j * np.remainder(np.outer((a + q * np.arange(nq)) * dt, freqs), _TWO_PI))
    fine = np.exp(-1j * np.outer(np.arange(q) * dt, freqs))
    return (coarse[:, None, :] * fine[None, :, :]).reshape(nq * q, -1)[:m]


def _select(gram, bvec, yy, n, design, forced, criterion, active):
    """Forward selection of nuisance groups by an information criterion (joint over channels).

    Each step scores every candidate group at once: the trials that add a group of the same
    size are stacked and solved in one batched call (LAPACK's gesv on each matrix, as one call
    per trial would: the scores are the same to the last bit, without ~100 Python-level solves
    per demodulation).
    """
    pen = math.log(n) if criterion == "bic" else 2.0
    nact = int(active.sum())
    bact = bvec[:, active]
    yya = yy[active]
    floor = yya * 1e-15 + 1e-300

    def scores(trials):
        # The criterion of each trial's columns; trials of equal size solved as one stack.
        out = [math.inf] * len(trials)
        by_size = {}
        for t, cols in enumerate(trials):
            by_size.setdefault(len(cols), []).append(t)
        for size, ts in by_size.items():
            idx = np.array([trials[t] for t in ts])  # (T, p)
            g = gram[idx[:, :, None], idx[:, None, :]]  # (T, p, p)
            b = bact[idx]  # (T, p, C)
            try:
                beta = np.linalg.solve(g, b)
            except np.linalg.LinAlgError:  # one singular trial: score them one by one
                for t in ts:
                    out[t] = scores([trials[t]])[0] if len(ts) > 1 else math.inf
                continue
            for k, t in enumerate(ts):
                rss = yya - np.einsum("pc,pc->c", beta[k], b[k])
                rss = np.maximum(rss, floor)
                out[t] = float(n * np.sum(np.log(rss / n)) + nact * size * pen)
        return out

    chosen = [("offset",)]
    cols = [0, 1, 2]
    drift = 0
    for key in forced:
        if key[0] == "drift":
            for deg in range(drift + 1, key[1] + 1):
                cols = cols + design.groups[("drift", deg)]
            drift = max(drift, key[1])
        else:
            cols = cols + design.groups[key]
            chosen.append(key)
    if nact == 0:
        return cols, chosen, drift, math.nan
    best = scores([cols])[0]
    remaining = [k for k in design.groups if k[0] != "drift" and k not in chosen]
    while True:
        trials = []
        if drift < design.max_drift:
            trials.append((("drift", drift + 1), cols + design.groups[("drift", drift + 1)]))
        for key in remaining:
            trials.append((key, cols + design.groups[key]))
        if not trials:
            break
        found = scores([c for _, c in trials])
        i = int(np.argmin(found))
        if not found[i] < best:
            break
        key, cols = trials[i]
        best = found[i]
        if key[0] == "drift":
            drift += 1
        else:
            chosen.append(key)
            remaining.remove(key)
    return cols, chosen, drift, best


@fill_doc
def demodulate_accurate(
    x,
    omega,
    dt,
    t0=0.0,
    lap_phase=None,
    lap_omega=None,
    max_drift_degree=3,
    max_lap_harmonics=10,
    max_excitation_harmonics=3,
    criterion="bic",
    n_noise_bins=10,
    whole_periods=True,
    signal_is_lap_harmonic=False,
):
    """Accurate tier: sine fit with nuisance regressors chosen by an information criterion.

    All channels share one design (so their errors' cross-covariance, needed by ratios such as
    H = F/Y, is consistent); terms are added by forward selection while the criterion, summed over
    the channels, decreases. A lap harmonic within the frequency resolution 2π/T of ω is always
    included (and flagged) so that the covariance shows the confusion.

    Parameters
    ----------
    x : array_like, shape (..., N)
        Samples; leading dimensions are channels. A sample NaN in any channel is left out of all.
        [channel unit]
    %(omega_dt)s
    %(t0)s
    lap_phase : array_like, shape (N,), optional
        Lap phase 2π x / L of each sample (from the lap pulses). [rad]
    lap_omega : float, optional
        Lap angular frequency 2π v / L; estimated from `lap_phase` when not given; without either,
        no lap harmonics are tried. [rad s-1]
    max_drift_degree : int, default 3
        Highest Legendre degree of the drift polynomial tried. [1]
    max_lap_harmonics : int, default 10
        Highest lap harmonic tried. [1]
    max_excitation_harmonics : int, default 3
        Highest excitation harmonic tried (1 = none). [1]
    criterion : {"bic", "aic"}
        Information criterion.
    n_noise_bins : int, default 10
        DFT bins on each side of ω used for the residual noise density; over two laps or more,
        bins on a lap harmonic are skipped (a lap-periodic line is not noise at ω). [1]
    %(whole_periods)s
    signal_is_lap_harmonic : bool, default False
        The excitation is itself a lap harmonic (rippled_horizontal: ω = v k with k = 2πj/L): that
        harmonic is not tried as a nuisance and not flagged.

    Returns
    -------
    LockinResult
        ``model`` holds the terms chosen and the criterion's value.

    Raises
    ------
    DemodulationError
        An empty record, fewer than one period, ω at or above Nyquist, fewer valid samples than
        regressors, a bad criterion or lap phase.
    """
    omega, dt = _check_omega_dt(omega, dt)
    if criterion not in ("bic", "aic"):
        raise DemodulationError(f"criterion must be 'bic' or 'aic', got {criterion!r}")
    rec = _accurate_record(x, omega, dt, whole_periods, lap_phase, lap_omega)
    design, forced, lines = _accurate_design(
        rec,
        omega,
        dt,
        max_drift_degree,
        max_lap_harmonics,
        max_excitation_harmonics,
        signal_is_lap_harmonic,
    )
    y, valid = rec.y, rec.valid
    gram = design.gram(valid)
    if gram is None:
        gram, bvec = _chunk_sums(
            design, valid, lambda a, b, xd: xd.T @ xd, lambda a, b, xd: xd.T @ y[:, a:b].T
        )
        design.keep_gram(valid, gram)
    else:
        (bvec,) = _chunk_sums(design, valid, lambda a, b, xd: xd.T @ y[:, a:b].T)
    yy = np.einsum("cn,cn->c", y, y)
    cols, chosen, drift, crit = _select(
        gram, bvec, yy, rec.n_valid, design, forced, criterion, yy > 0
    )
    g = gram[np.ix_(cols, cols)]
    scale = np.sqrt(np.diag(g))
    gn = g / np.outer(scale, scale)
    model = _accurate_model(chosen, drift, criterion, crit, float(np.linalg.cond(gn)))
    if not model["condition"] < 1e12:
        return _unidentifiable(rec, omega, model)
    ginv = np.linalg.inv(gn) / np.outer(scale, scale)
    beta = ginv @ bvec[cols]  # (p, C)
    amp_rel = beta[1] - 1j * beta[2]
    fitted = [j * rec.lap_omega for j in model["lap_harmonics"]] + [
        h * omega for h in model["excitation_harmonics"]
    ]
    freqs = noise_frequencies(
        omega, dt, rec.n_use, fitted, n_noise_bins, rec.lap_omega if lines else None
    )
    dens, dof = _residual_density(design, rec, beta, cols, freqs, dt, model)
    cov = (ginv[1, 1] + ginv[2, 2]) * dens
    _lap_amplitudes(model, design, cols, beta, ginv, dens)
    return _finish(
        amp_rel,
        cov,
        omega,
        t0,
        rec.lead,
        n_periods=rec.n_periods,
        n_samples=rec.n_valid,
        n_masked=rec.n_masked,
        tier="accurate",
        flags=rec.flags,
        model=model,
        noise_dof=dof,
    )


@dataclasses.dataclass
class _Record:
    """The accurate tier's input, cut to whole periods, centred, NaN samples zeroed."""

    y: np.ndarray  # (C, n_use) float64, channel means taken out, 0 where not valid
    valid: np.ndarray  # (n_use,) bool: finite in every channel (and in the lap phase)
    lead: tuple
    n_use: int
    n_periods: float
    n_valid: int
    n_masked: int
    lap_phase: np.ndarray | None
    lap_omega: float | None
    flags: list


def _accurate_record(x, omega, dt, whole_periods, lap_phase, lap_omega):
    """Check and centre the samples; the lap phase cut to match, its frequency estimated."""
    xc, lead = _as_channels(x)
    n_all = xc.shape[1]
    if whole_periods:
        n_use, n_periods = whole_period_samples(n_all, omega, dt)
    else:
        n_use, n_periods = n_all, n_all * dt * omega / _TWO_PI
        whole_period_samples(n_all, omega, dt)
    y = np.array(xc[:, :n_use], dtype=np.float64)
    if np.isinf(y).any():
        raise DemodulationError("infinite sample in the record")
    if lap_phase is not None:
        lap_phase = np.asarray(lap_phase, dtype=np.float64)[:n_use]
        if lap_phase.shape != (n_use,):
            raise DemodulationError("lap_phase must have one value per sample")
        if lap_omega is None:
            ok = np.isfinite(lap_phase)
            un = np.unwrap(lap_phase[ok])
            where = np.flatnonzero(ok)
            lap_omega = abs(un[-1] - un[0]) / (dt * (where[-1] - where[0]))
    valid = np.all(np.isfinite(y), axis=0)
    if lap_phase is not None:
        valid &= np.isfinite(lap_phase)
    n_valid = int(valid.sum())
    n_masked = n_use - n_valid
    if n_valid < 8:
        raise DemodulationError(f"only {n_valid} valid samples: too few to fit")
    y[:, ~valid] = 0.0
    mean = y.sum(axis=1) / n_valid
    y -= mean[:, None]  # centring first keeps tiny amplitudes on large offsets exact
    y[:, ~valid] = 0.0
    return _Record(
        y,
        valid,
        lead,
        n_use,
        n_periods,
        n_valid,
        n_masked,
        lap_phase,
        lap_omega,
        ["masked_samples"] if n_masked else [],
    )


def _accurate_design(
    rec,
    omega,
    dt,
    max_drift_degree,
    max_lap_harmonics,
    max_excitation_harmonics,
    signal_is_lap_harmonic,
):
    """Candidate regressors, the terms forced into the model, and whether lap lines resolve."""
    nyq = math.pi / dt
    res = _TWO_PI / (rec.n_use * dt)  # frequency resolution of the record [rad s-1]
    lap_js, forced, lines = [], [], False
    if rec.lap_omega is not None and rec.lap_omega > 0:
        if rec.lap_phase is None:
            rec.lap_phase = np.remainder(rec.lap_omega * dt * np.arange(rec.n_use), _TWO_PI)
        lap_js, forced, lines = _lap_candidates(
            omega, rec.lap_omega, nyq, res, max_lap_harmonics, signal_is_lap_harmonic, rec.flags
        )
    if 2 * (nyq - omega) < res:
        rec.flags.append("near_nyquist")  # ω and its alias -ω + 2π/dt are not resolved
    harm_hs = [h for h in range(2, int(max_excitation_harmonics) + 1) if h * omega < 0.95 * nyq]
    max_drift = int(max_drift_degree)
    if rec.n_periods < FEW_PERIODS:
        rec.flags.append("few_periods")
        if max_drift >= 1:
            forced.append(("drift", 1))  # a slow sine and a trend trade off: show it
    design = _shared_design(
        _Design(rec.n_use, omega * dt, rec.lap_phase, max_drift, lap_js, harm_hs)
    )
    p_all = len(design.columns)
    if rec.n_valid <= p_all + 2:
        raise DemodulationError(f"{rec.n_valid} valid samples cannot fit {p_all} regressors")
    return design, forced, lines


def _lap_candidates(omega, lap_omega, nyq, res, max_lap_harmonics, signal_is_lap_harmonic, flags):
    """Lap harmonics to try, those forced in (confounded with ω), and whether lines resolve."""
    jmax = int(min(max_lap_harmonics, math.floor(0.95 * nyq / lap_omega)))
    lap_js = list(range(1, jmax + 1))
    forced = []
    j0 = round(omega / lap_omega)
    if signal_is_lap_harmonic:
        # The excitation itself repeats every lap (a ripple shaped on the circular track):
        # its lap harmonic is the signal, not a nuisance.
        if j0 < 1 or abs(omega - j0 * lap_omega) > 1e-6 * omega:
            raise DemodulationError(
                f"signal_is_lap_harmonic: omega = {omega:.6g} rad/s is not a multiple of the "
                f"lap frequency {lap_omega:.6g} rad/s"
            )
        lap_js = [j for j in lap_js if j != j0]
    for j in (j0 - 1, j0, j0 + 1):
        if signal_is_lap_harmonic and j == j0:
            continue
        if j >= 1 and abs(omega - j * lap_omega) < res:
            flags.append("confounded_lap_harmonic")
            if j not in lap_js:
                lap_js.append(j)
            forced.append(("lap", j))
    lines = lap_omega >= 2.0 * res
    if lines:
        # Over two laps or more, a lap-periodic channel (the bed's roughness under a
        # telemeter) is a comb of lines, not noise: the ones next to ω are candidates of the
        # model too, so that masked samples or a record of not-quite-whole laps cannot leak
        # them into ω; and no line counts in the noise density (below).
        for j in range(max(1, j0 - NEAR_LAP_LINES), j0 + NEAR_LAP_LINES + 1):
            if (signal_is_lap_harmonic and j == j0) or j * lap_omega >= 0.95 * nyq:
                continue
            if j not in lap_js:
                lap_js.append(j)
    return lap_js, forced, lines


def _chunk_sums(design, valid, *terms):
    """Σ over the design's chunks of each ``term(a, b, xd)``: the accurate tier's one chunk loop.

    ``xd`` holds the design rows of samples [a, b), zeroed where a sample is not valid, so that
    a masked sample contributes nothing to any sum (the record's own samples are zero there).
    """
    sums = [0.0] * len(terms)
    for a in range(0, design.n_use, _DESIGN_CHUNK):
        b = min(a + _DESIGN_CHUNK, design.n_use)
        xd = design.chunk(a, b)
        bad = ~valid[a:b]
        if bad.any():  # a copy: the design's own rows serve the next demodulation too
            xd = xd.copy(order="K")
            xd[bad] = 0.0
        for i, term in enumerate(terms):
            sums[i] = sums[i] + term(a, b, xd)
    return sums


def _accurate_model(chosen, drift, criterion, crit, cond):
    """The ``model`` dict of the terms the criterion chose."""
    lap_used = sorted(k[1] for k in chosen if k[0] == "lap")
    harm_used = sorted(k[1] for k in chosen if k[0] == "harm")
    terms = (
        ["offset"]
        + ([f"drift{drift}"] if drift else [])
        + [f"lap{j}" for j in lap_used]
        + [f"harm{h}" for h in harm_used]
    )
    return {
        "terms": terms,
        "drift_degree": drift,
        "lap_harmonics": lap_used,
        "excitation_harmonics": harm_used,
        "criterion": criterion,
        "criterion_value": crit,
        "condition": cond,
    }


def _unidentifiable(rec, omega, model):
    """The result when ω cannot be told apart from a nuisance term: NaN amplitude, inf stderr."""
    rec.flags.append("unidentifiable")
    model["noise"] = "not estimated"
    c = rec.y.shape[0]
    amp = np.full(c, np.nan + 1j * np.nan)
    cov = np.diag(np.full(c, np.inf)).astype(complex)
    return LockinResult(
        amplitude=amp.reshape(rec.lead),
        stderr=np.full(rec.lead, np.inf),
        cov=cov,
        snr=np.full(rec.lead, np.nan),
        omega=omega,
        n_periods=rec.n_periods,
        n_samples=rec.n_valid,
        n_masked=rec.n_masked,
        tier="accurate",
        flags=sorted(set(rec.flags)),
        model=model,
    )


def _residual_density(design, rec, beta, cols, freqs, dt, model):
    """White-equivalent (cross) noise variance of the residual, in the bins `freqs` next to ω.

    With fewer than four bins, the white-noise residual variance (flagged). Returns the
    density and its degrees of freedom (2 per complex bin; n − p for the white-noise one).
    """
    y = rec.y

    def residual(a, b, xd):
        return y[:, a:b] - beta.T @ xd[:, cols].T  # zero at masked samples: both terms are

    if len(freqs) >= 4:
        (rdft,) = _chunk_sums(
            design, rec.valid, lambda a, b, xd: residual(a, b, xd) @ _phasors(a, b, dt, freqs)
        )
        model["noise"] = f"residual density in {freqs.size} bins next to omega"
        return (rdft @ rdft.conj().T) / freqs.size / rec.n_valid, 2.0 * freqs.size

    def residual_gram(a, b, xd):
        r = residual(a, b, xd)
        return r @ r.T

    (r2,) = _chunk_sums(design, rec.valid, residual_gram)
    rec.flags.append("white_noise_stderr")
    model["noise"] = "white-noise residual variance"
    nfree = max(rec.n_valid - len(cols), 1)
    return (r2 / nfree).astype(complex), float(nfree)


def _lap_amplitudes(model, design, cols, beta, ginv, dens):
    """Fitted lap harmonics per channel, as complex amplitudes on the lap phase (Re(L e^{ijθ})).

    A ratio of channels can use them (e.g. the disturbance next to a ripple's own harmonic);
    their covariance E[δL_c δL_d*] uses the noise density near ω.
    """
    model["lap_amplitudes"] = {}
    model["lap_covariance"] = {}
    for j in model["lap_harmonics"]:
        ic, is_ = (cols.index(k) for k in design.groups[("lap", j)])
        model["lap_amplitudes"][j] = beta[ic] - 1j * beta[is_]
        model["lap_covariance"][j] = (ginv[ic, ic] + ginv[is_, is_]) * dens


# --------------------------------------------------------------------------------------------
# dispatch, frequency refinement, xarray


@fill_doc
def demodulate(x, omega, dt, t0=0.0, tier="fast", **kwargs):
    """Complex amplitude of each channel at ω by the tier's demodulation route.

    Parameters
    ----------
    x : array_like, shape (..., N)
        Samples; leading dimensions are channels. [channel unit]
    %(omega_dt)s
    %(t0)s
    tier : str or washfit.core.tiers.Tier
        ``"fast"`` or ``"accurate"`` (resolved by :func:`washfit.core.tiers.resolve_tier`; its
        ``demodulation`` route is taken). [-]
    **kwargs
        Passed to :func:`demodulate_fast` or :func:`demodulate_accurate`. The fast route ignores
        the accurate tier's nuisance options; given ``lap_omega`` it flags
        ``confounded_lap_harmonic`` from the metadata (:func:`lap_confusion`: it fits no lap
        terms), and with ``signal_is_lap_harmonic`` it neither flags that nor leaves the lap
        lines out of its noise estimate (the signal is one of them).

    Returns
    -------
    LockinResult
        The fit of the tier's demodulation route.

    Raises
    ------
    washfit.core.tiers.TierError
        An unknown tier.
    DemodulationError
        As the tier's function.
    """
    route = resolve_tier(tier).demodulation
    if route == "accurate":
        return demodulate_accurate(x, omega, dt, t0=t0, **kwargs)
    return _demodulate_fast_route(x, omega, dt, t0, **kwargs)


def _demodulate_fast_route(
    x, omega, dt, t0, lap_omega=None, signal_is_lap_harmonic=False, **kwargs
):
    """The fast tier as :func:`demodulate` runs it (lap metadata used for flags and noise)."""
    keep = {
        k: v
        for k, v in kwargs.items()
        if k in ("whole_periods", "n_segments", "block", "n_noise_bins")
    }
    res = demodulate_fast(
        x, omega, dt, t0=t0, lap_omega=None if signal_is_lap_harmonic else lap_omega, **keep
    )
    if (
        lap_omega
        and not signal_is_lap_harmonic
        and lap_confusion(omega, lap_omega, res.n_samples * float(dt))
    ):
        res.flags = sorted(set(res.flags) | {"confounded_lap_harmonic"})
    return res


def refine_omega(x, omega, dt, span=1.0):
    """Refine ω from a reference channel: maximise its fitted amplitude near ω.

    Parameters
    ----------
    x : array_like, shape (N,)
        Reference channel (e.g. the stage command); NaN samples are left out. [channel unit]
    omega : float
        Nominal angular frequency (from the metadata). [rad s-1]
    dt : float
        Sample interval. [s]
    span : float, default 1
        Search half-width in units of the record's resolution 2π/T. [1]

    Returns
    -------
    float
        The refined angular frequency. [rad s-1]

    Raises
    ------
    DemodulationError
        As :func:`demodulate_fast`.
    """
    from scipy.optimize import minimize_scalar

    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise DemodulationError("refine_omega needs one channel")
    ok = np.isfinite(x)
    if ok.sum() < 8:
        raise DemodulationError("refine_omega: fewer than 8 valid samples")
    whole_period_samples(x.size, omega, dt)  # at least one period
    res = _TWO_PI / (x.size * dt)
    n = np.flatnonzero(ok).astype(float)  # NaN samples are left out
    xc = x[ok] - x[ok].mean()

    def neg(w):
        # Energy of the three-parameter fit (= Σx² − RSS): maximal at the true ω of a tone.
        th = np.remainder(w * dt * n, _TWO_PI)
        design = np.stack([np.ones_like(th), np.cos(th), np.sin(th)], axis=1)
        beta, *_ = np.linalg.lstsq(design, xc, rcond=None)
        return -float(beta @ (design.T @ xc))

    out = minimize_scalar(
        neg,
        bounds=(omega - span * res, omega + span * res),
        method="bounded",
        options={"xatol": res * 1e-6},
    )
    return float(out.x)


def demodulate_xr(obj, omega, tier="fast", dim="time", lap_phase=None, **kwargs):
    """Demodulate an xarray DataArray (or every variable of a Dataset) along `dim`.

    The numpy kernel is lifted with :func:`xarray.apply_ufunc` over the core dimension `dim`;
    other dimensions are channels. Time and its step come from the `dim` coordinate.

    Parameters
    ----------
    obj : xarray.DataArray or xarray.Dataset
        Samples with a uniformly sampled coordinate `dim`. [channel unit]
    omega : float
        Angular frequency. [rad s-1]
    tier : {"fast", "accurate"}
        Speed against accuracy.
    dim : str, default "time"
        Sampling dimension (its coordinate is in seconds). [s]
    lap_phase : xarray.DataArray, optional
        Lap phase 2π x / L along `dim` (accurate tier). [rad]
    **kwargs
        Passed to :func:`demodulate`.

    Returns
    -------
    xarray.Dataset or dict
        For a DataArray, a Dataset with ``amplitude`` (complex), ``stderr`` and ``snr`` over the
        remaining dims and attrs ``omega``, ``n_periods``, ``tier``, ``flags``; for a Dataset, a
        dict of those per variable.

    Raises
    ------
    DemodulationError
        When `dim` has no uniform coordinate, or as :func:`demodulate`.
    """
    import xarray as xr

    if isinstance(obj, xr.Dataset):
        return {
            name: demodulate_xr(obj[name], omega, tier=tier, dim=dim, lap_phase=lap_phase, **kwargs)
            for name in obj.data_vars
            if dim in obj[name].dims
        }
    t = np.asarray(obj[dim].values, dtype=np.float64)
    if t.size < 2:
        raise DemodulationError(f"coordinate {dim!r} needs at least two samples")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not np.allclose(np.diff(t), dt, rtol=1e-6, atol=0):
        raise DemodulationError(f"coordinate {dim!r} is not uniformly sampled")
    meta = {}

    def kernel(a, *lp):
        kw = dict(kwargs)
        if lp:
            kw["lap_phase"] = lp[0]
        r = demodulate(a, omega, dt, t0=t[0], tier=tier, **kw)
        meta["result"] = r
        return r.amplitude, r.stderr, r.snr

    args = [obj]
    core = [[dim]]
    if lap_phase is not None:
        args.append(lap_phase)
        core.append([dim])
    amp, err, snr = xr.apply_ufunc(
        kernel, *args, input_core_dims=core, output_core_dims=[[], [], []], keep_attrs=False
    )
    r = meta["result"]
    out = xr.Dataset({"amplitude": amp, "stderr": err, "snr": snr})
    units = obj.attrs.get("units")
    if units:
        out["amplitude"].attrs["units"] = units
        out["stderr"].attrs["units"] = units
    out.attrs.update(
        omega=r.omega,
        n_periods=r.n_periods,
        n_samples=r.n_samples,
        tier=r.tier,
        flags=";".join(r.flags),
    )
    return out


def lap_confusion(omega, lap_omega, duration):
    """Whether ω lies within the frequency resolution 2π/T of a lap harmonic j ω_lap (j ≥ 1).

    Parameters
    ----------
    omega : float
        Excitation angular frequency. [rad s-1]
    lap_omega : float
        Lap angular frequency 2π v / L. [rad s-1]
    duration : float
        Record length T. [s]

    Returns
    -------
    int or None
        The confounded harmonic j, or None.

    Raises
    ------
    DemodulationError
        When `lap_omega` or `duration` is not positive.
    """
    if not (lap_omega > 0 and duration > 0):
        raise DemodulationError("lap_confusion needs a positive lap frequency and duration")
    j = max(1, round(omega / lap_omega))
    return j if abs(omega - j * lap_omega) < _TWO_PI / duration else None
