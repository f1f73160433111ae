"""
Choose the next runs with design
================================

``washfit design`` (here its function, :func:`washfit.design.campaign.design_from_outputs`)
reads an analysed campaign's constants and runs and chooses the runs that shrink the error of a
target most: here the critical velocity v_c at a plow mass of 0.25 kg, six runs. The runs chosen
for precision lie inside the region the laws were fitted on; the test run sits at the onset,
where v_c is decided (outside that region: it tests the laws there).
"""

# %%
import matplotlib.pyplot as plt
from _shared import analysed_campaign

import washfit
from washfit.design.campaign import design_from_outputs

out = analysed_campaign()
design = design_from_outputs(out, "v_c", 6, plow_mass=0.25)
print("\n".join(design["summary"][:2]))
chosen = design["runs"]
chosen[["scene", "velocity", "plowed_mass", "omega", "role", "v_c_stderr_after"]]

# %%
runs = washfit.open_results(out).runs
flat = runs.where(runs.scene == "imposed_flat", drop=True)
fig, ax = plt.subplots(figsize=(6, 4))
sc = ax.scatter(
    flat.velocity,
    flat.omega,
    c=flat.plowed_mass,
    marker="o",
    s=20,
    cmap="viridis",
    label="campaign's imposed_flat runs",
)
for role, marker in (("precision", "*"), ("test", "X")):
    sel = chosen[chosen["role"] == role]
    ax.scatter(
        sel["velocity"],
        sel["omega"],
        c=sel["plowed_mass"],
        cmap="viridis",
        marker=marker,
        s=160,
        edgecolors="k",
        vmin=float(flat.plowed_mass.min()),
        vmax=float(flat.plowed_mass.max()),
        label=f"next runs: {role} ({len(sel)})",
    )
fig.colorbar(sc, ax=ax, label="⟨M⟩ [kg]")
ax.set_xlabel("v [m s-1]")
ax.set_ylabel("ω [rad s-1]")
ax.set_yscale("log")
ax.legend(fontsize="x-small", loc="upper left")
fig.tight_layout()
