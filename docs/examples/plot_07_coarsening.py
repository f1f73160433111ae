"""
A saturating, coarsening bed: the coarsening rate against the simulator's truth
===============================================================================

The paper's model is linear; past its window the pattern saturates and, on real tracks, its
wavelength grows (coarsening). washfit's simulator can clip the imprint at a saturation
amplitude A_s and, once the bed reaches A_s / 2, hand a share κ of each track mode's power to the
next longer mode at every passage. Here one free_flat run (m = 0.25 kg, v = 1.6 m/s, 80 laps,
A_s = 1 mm, κ = 0.3) goes through the rig's TDMS file and washfit's free-run analysis; its
measured centroid wavelength per bed (both telemeters averaged) is set against the noiseless
beds' (``truth.json``'s ``bed_wavelength_centroid``), and the fitted rate against theirs over the
same beds.
"""

# %%
import tempfile
import tomllib

import matplotlib.pyplot as plt
import numpy as np
from _shared import ROOT

from washfit.free.freeplow import analyze_free_run
from washfit.io import read_run
from washfit.records.display import value_pm
from washfit.simulate import load_config, simulate_run, write_simulated_run

with open(ROOT / "synthetic_data" / "example_campaign.toml", "rb") as fh:
    config = tomllib.load(fh)  # the example's rig, sensors and constants
config["group"] = [
    dict(
        scene="free_flat",
        velocity=1.6,
        plow_mass=0.25,
        n_laps=80,
        saturation_amplitude=1e-3,
        coarsening=0.3,
    )
]
cfg = load_config(config)
run = simulate_run(cfg.runs[0], cfg, seed=2)
with tempfile.TemporaryDirectory() as tmp:
    row = analyze_free_run(read_run(str(write_simulated_run(run, tmp)[0])))

bed = np.asarray(row["window_wavelength_bed"], float)
measured = np.array([np.nan if x is None else x for x in row["window_wavelength_centroid"]])
truth = np.array([np.nan if x is None else x for x in run.truth["bed_wavelength_centroid"]])
first, last = row["coarsening_first"], row["coarsening_last"]
fitted = np.arange(int(first), int(last) + 1)
true_rate = np.polyfit(fitted, truth[fitted], 1)[0]
print(
    f"linear window: beds {row['growth_window_first']:g}-{row['growth_window_last']:g}; "
    f"coarsening from lap {run.truth['coarsening_onset_lap']}\n"
    f"coarsening rate {value_pm(1e3 * row['coarsening_rate'], 1e3 * row['coarsening_rate_stderr'])}"
    f" mm per lap (error from: {row['coarsening_error']}), noiseless beds {1e3 * true_rate:.4f}"
)

# %%
# The measured centroid follows the noiseless beds'; the shaded beds are those the rate is
# fitted over (after the linear window).
fig, ax = plt.subplots(figsize=(7, 3.6))
ax.plot(np.arange(truth.size), truth * 1e3, "k-", lw=1.5, label="noiseless beds (truth)")
ax.plot(bed, measured * 1e3, "o", ms=3, label="measured, both telemeters")
mid = fitted.mean()
sel = np.isin(bed, fitted)
ax.plot(
    fitted,
    1e3 * (np.nanmean(measured[sel]) + row["coarsening_rate"] * (fitted - mid)),
    "C3-",
    lw=2,
    label="fitted rate",
)
ax.axvspan(first, last, color="0.92", zorder=0)
ax.set_xlabel("bed (lap)")
ax.set_ylabel("centroid wavelength [mm]")
ax.legend(fontsize="small")
fig.tight_layout()
