"""
Fast against accurate tier on the same runs
===========================================

washfit demodulates a run by one of two routes (``--tier``): *fast*, one least-squares fit at ω,
and *accurate*, which also fits the nuisance terms that real runs carry (an offset's slow drift,
the track's lap harmonics) and so keeps them out of H. Here both tiers analyse the same six
imposed_flat runs of the example campaign; the lower panel shows their difference in units of
the accurate tier's error.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from _shared import CAMPAIGN

from washfit.demod.transfer import analyze_run
from washfit.io import read_run

files = sorted(CAMPAIGN.glob("IF-M0.58-v0.60-*.tdms"))
rows = {tier: [] for tier in ("fast", "accurate")}
for f in files:
    ds = read_run(f)
    for tier in rows:
        rows[tier].append(analyze_run(ds, tier=tier))
omega = np.array([r["omega"] for r in rows["fast"]])
H = {t: np.array([r["H_re"] + 1j * r["H_im"] for r in rs]) for t, rs in rows.items()}
err = {t: np.array([r["H_stderr"] for r in rs]) for t, rs in rows.items()}
print("accurate tier's nuisance terms:", rows["accurate"][0]["nuisance"])
d = (H["fast"] - H["accurate"]) / err["accurate"]
print(f"largest |fast - accurate| / sigma: {np.max(np.abs(np.r_[d.real, d.imag])):.2f}")

# %%
fig, (ax, ax_d) = plt.subplots(2, 1, sharex=True, figsize=(6, 5), height_ratios=(2, 1))
# the tiers side by side (ω shifted by ±3 % for the eye): Re H filled, Im H open
for tier, color, shift in (("fast", "C0", 0.97), ("accurate", "C1", 1.03)):
    for name, part, fill in (("Re", np.real, "full"), ("Im", np.imag, "none")):
        ax.errorbar(
            omega * shift,
            part(H[tier]),
            yerr=err[tier],
            fmt="o",
            color=color,
            fillstyle=fill,
            ms=5,
            capsize=2,
            label=f"{name} H, {tier}",
        )
    ax.set_ylabel("H [N m-1]")
ax_d.plot(omega, d.real, "o-", label="Re")
ax_d.plot(omega, d.imag, "o--", mfc="none", label="Im")
ax_d.axhline(0, color="0.5", lw=0.8)
ax_d.set_ylabel("(fast − accurate) / σ")
ax_d.set_xlabel("ω [rad s-1]")
ax_d.set_xscale("log")
ax.legend(fontsize="x-small", ncol=2)
ax_d.legend(fontsize="x-small")
fig.tight_layout()
