"""
Read one raw run and demodulate it by hand
==========================================

``washfit.io.read_run`` reads a raw run (TDMS here; CSV + JSON too) into a canonical xarray
Dataset: the lift f_l [N] and the plow height y [m] against time, the run's properties as
attributes. Demodulating at the imposed ω is a linear least-squares fit of
``a + Re(A e^{iωt})`` to each channel; H = A_lift / A_height. washfit's fast tier does this, with
errors, flags and the nuisance terms of the accurate tier (slow drift, lap harmonics) besides;
the hand-made H below agrees with its value to well within the error.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from _shared import CAMPAIGN

from washfit.demod.transfer import analyze_run
from washfit.io import read_run

ds = read_run(CAMPAIGN / "IF-M0.58-v0.60-k004.40.tdms")
omega = ds.attrs["velocity"] * ds.attrs["excitation_wavenumber"]  # ω = v k [rad s-1]
t = ds.time.values
print(ds.attrs["scene"], f"v = {ds.attrs['velocity']} m/s, ω = {omega:.3f} rad/s, {t[-1]:.1f} s")

# %%
# One design matrix [1, cos ωt, −sin ωt] for both channels: A = a_cos + i a_sin.
X = np.column_stack([np.ones_like(t), np.cos(omega * t), -np.sin(omega * t)])


def demodulate(signal):
    coef, *_ = np.linalg.lstsq(X, signal, rcond=None)
    return coef[0], coef[1] + 1j * coef[2], X @ coef


_, A_lift, fit_lift = demodulate(ds.lift.values)
_, A_y, fit_y = demodulate(ds.plow_height.values)
H_hand = A_lift / A_y
row = analyze_run(ds, tier="fast")
H_washfit = row["H_re"] + 1j * row["H_im"]
print(f"by hand:  H = {H_hand.real:8.1f} {H_hand.imag:+8.1f}i N/m")
print(
    f"washfit:  H = {H_washfit.real:8.1f} {H_washfit.imag:+8.1f}i N/m "
    f"(± {row['H_stderr']:.1f} per component)"
)

# %%
fig, (ax_f, ax_y) = plt.subplots(2, 1, sharex=True, figsize=(6, 4.5))
ax_f.plot(t, ds.lift, lw=0.5, color="0.6", label="lift, raw")
ax_f.plot(t, fit_lift, lw=1.2, label=f"fit, |A| = {abs(A_lift):.2f} N")
ax_y.plot(t, ds.plow_height * 1e3, lw=0.5, color="0.6", label="plow height, raw")
ax_y.plot(t, fit_y * 1e3, lw=1.2, label=f"fit, |A| = {abs(A_y) * 1e3:.2f} mm")
ax_f.set_ylabel("f_l [N]")
ax_y.set_ylabel("y [mm]")
ax_y.set_xlabel("time [s]")
ax_y.set_xlim(0, 10)
for ax in (ax_f, ax_y):
    ax.legend(loc="upper right", fontsize="small")
fig.tight_layout()
