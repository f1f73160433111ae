"""
Open a campaign's results and plot H(ω) for one group
=====================================================

``washfit.open_results`` gives the outputs of ``washfit analyze`` as xarray Datasets with units
and long names on every variable, and the constants as a record. Here: the imposed_flat runs of
one group (one plowed mass ⟨M⟩ and one velocity v) of the shipped example campaign, their
transfer function H = f_l / y against the excitation's ω with 1σ error bars, and the campaign's
law H = −B0 v + i(P v / ω − C0 ⟨M⟩ P v ω / (v + v0)²) drawn from the fitted constants.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from _shared import analysed_campaign

import washfit
from washfit.model.models import H_law

res = washfit.open_results(analysed_campaign())
res

# %%
# The runs Dataset is indexed by run_id; one group is a selection on three variables.
runs = res.runs
mass, velocity = 0.58, 0.6
group = runs.where(
    (runs.scene == "imposed_flat") & (runs.plowed_mass == mass) & (runs.velocity == velocity),
    drop=True,
).sortby("omega")
H = group.H_re.values + 1j * group.H_im.values
print(
    f"{group.sizes['run_id']} runs, ω in [{group.omega.min().item():.2f}, "
    f"{group.omega.max().item():.2f}] {group.omega.attrs['units']}"
)

# %%
# The law from the constants (constants.json) on a fine ω grid.
c = res.constants
w = np.geomspace(group.omega.min().item() / 1.5, group.omega.max().item() * 1.5, 200)
law = H_law(w, velocity, mass, *(c.value(n) for n in ("B0", "C0", "v0", "P")))

fig, (ax_re, ax_im) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
for ax, part, curve, name in ((ax_re, H.real, law.real, "Re H"), (ax_im, H.imag, law.imag, "Im H")):
    ax.errorbar(group.omega, part, yerr=group.H_stderr, fmt="o", ms=4, capsize=2, label="runs")
    ax.plot(w, curve, "-", label="law, fitted constants")
    ax.set_ylabel(f"{name} [{group.H_re.attrs['units']}]")
ax_im.set_xscale("log")
ax_im.set_xlabel(f"ω [{group.omega.attrs['units']}]")
ax_re.legend(loc="best", fontsize="small")
ax_re.set_title(f"imposed_flat, ⟨M⟩ = {mass} kg, v = {velocity} m/s")
fig.tight_layout()
