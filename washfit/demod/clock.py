"""A run's clock: the timing every demodulation of one run shares, as one record.

:class:`RunClock` holds the sample times, the excitation's angular frequency and the lap timing
(phase of each sample on the circular track and the lap frequency), so that the per-run stages
(:mod:`washfit.demod.transfer`, and after it the free-plow analysis) hand one object to each step
instead of five timing values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RunClock"]


@dataclass(frozen=True)
class RunClock:
    """The timing of one run.

    Attributes
    ----------
    t : numpy.ndarray
        Absolute time of each sample (the dataset's ``time`` coordinate), float64. [s]
    dt : float
        Sample interval, (t[-1] - t[0]) / (N - 1). [s]
    omega : float
        Angular frequency demodulated at (v k, or refined from the reference channel). [rad s-1]
    omega_nominal : float
        v k from the run's properties. [rad s-1]
    lap_phase : numpy.ndarray or None
        Lap phase 2π x / L of each sample; None without an ``x`` coordinate or track length. [rad]
    lap_omega : float or None
        Lap angular frequency 2π v / L. [rad s-1]
    lap_signal : bool
        The excitation is itself a lap harmonic (a ripple shaped on the circular track,
        k = 2πj/L): that harmonic is the signal, not a nuisance. [-]
    """

    t: np.ndarray
    dt: float
    omega: float
    omega_nominal: float
    lap_phase: np.ndarray | None = None
    lap_omega: float | None = None
    lap_signal: bool = False

    @property
    def t0(self):
        """Time of the first sample. [s]"""
        return self.t[0]

    @property
    def n_samples(self):
        """Samples in the record. [1]"""
        return self.t.size

    @property
    def lap_harmonic(self):
        """The lap harmonic j0 = round(ω / ω_lap) the excitation sits on (None without laps). [1]"""
        if self.lap_omega is None:
            return None
        return round(self.omega / self.lap_omega)

    @staticmethod
    def is_lap_harmonic(omega, lap_omega):
        """Whether ω is a multiple of the lap frequency (to 1e-6 relative).

        Parameters
        ----------
        omega : float
            Angular frequency. [rad s-1]
        lap_omega : float or None
            Lap angular frequency. [rad s-1]

        Returns
        -------
        bool
        """
        if lap_omega is None:
            return False
        q = omega / lap_omega
        return bool(abs(q - round(q)) < 1e-6 * q)
