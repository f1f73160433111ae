"""A bed's pattern from its track-mode spectrum: the dominant and the centroid wavelength.

One estimator shared by the free-plow analysis (:mod:`washfit.free.saturation`, which measures
the coarsening from the telemeters' beds) and the simulator's truth (:mod:`washfit.simulate.scenes`,
which applies it to the noiseless beds it integrated), so that the two are the same number.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PATTERN_BAND", "wavelength_per_bed"]

#: Half-width of a pattern's band around its peak's wavenumber, relative (the free_flat rms
#: growth's band, washfit.free.freeplow). [1]
PATTERN_BAND = 0.25


def wavelength_per_bed(k, A, band):
    """Dominant wavelength and the pattern band's centroid wavelength of each bed.

    Parameters
    ----------
    k : array_like
        Wavenumbers of the modes. [m-1]
    A : array_like of complex, shape (n_beds, n_modes)
        Mode amplitudes per bed. [m]
    band : array_like of int
        Indices of the modes of the wavenumber band. [1]

    Returns
    -------
    peak : numpy.ndarray
        2 pi / k of each bed's periodogram peak in the band. [m]
    centroid : numpy.ndarray
        2 pi / k_c, k_c the mean k of the band's modes weighted by |A_j|^4 (the power squared:
        the pattern's few strong modes outweigh the noise floor's many). [m]

    Raises
    ------
    IndexError
        When `band` indexes past the modes of `A`.
    """
    k = np.asarray(k, dtype=float)
    P = np.abs(np.asarray(A))[:, band] ** 2
    kb = k[band]
    kp = kb[np.argmax(P, axis=1)]
    # weights P^2: the pattern's modes outweigh the noise floor's many, and no peak is chosen,
    # so the centroid moves continuously with the spectrum (a window around the argmax leaps
    # when two peaks tie, at another bed in each reading)
    w = P**2
    with np.errstate(invalid="ignore", divide="ignore"):
        kc = np.sum(w * kb[None, :], axis=1) / np.sum(w, axis=1)
    return 2 * np.pi / kp, 2 * np.pi / kc
