"""
A free run's amplitude per lap, with its fitted window
======================================================

A free_growth run starts from a shaped ripple of one track mode and lets it grow or decay.
washfit takes the mode's amplitude ``|Z|`` over every two-lap window and fits the growth rate σ per
lap over the linear window it finds in the data. ``open_results(OUT).growth`` holds these per
window (dims ``run_id`` × ``window``, the rotation n as the window's coordinate; ``in_fit`` marks
the fitted window): the paper's Fig. 8 is one line per run.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from _shared import analysed_campaign

import washfit
from washfit.records.display import value_pm

res = washfit.open_results(analysed_campaign())
g = res.growth
g

# %%
# The one-liner: the amplitude per rotation of one run.
run = "FG-m0.25-v1.20-j24"
g.amplitude.sel(run_id=run).plot(marker="o", yscale="log")
plt.tight_layout()

# %%
# With its fitted window and the exponential e^(σ n) of runs.nc's σ over it, for three runs.
fig, ax = plt.subplots(figsize=(6, 4))
for run in ("FG-m0.25-v0.80-j20", "FG-m0.25-v1.20-j24", "FG-m0.50-v1.40-j15"):
    one = g.sel(run_id=run)
    sigma = res.runs.sigma.sel(run_id=run).item()
    err = res.runs.sigma_stderr.sel(run_id=run).item()
    (pts,) = ax.plot(one.window, one.amplitude * 1e3, "o", mfc="none", ms=4)
    fit = one.where(one.in_fit, drop=True)
    ax.plot(fit.window, fit.amplitude * 1e3, "o", color=pts.get_color(), ms=4)
    n = fit.window.values
    c0 = np.mean(np.log(fit.amplitude.values) - sigma * n)
    ax.plot(
        n,
        np.exp(c0 + sigma * n) * 1e3,
        "-",
        color=pts.get_color(),
        label=f"{run}: σ = {value_pm(sigma, err)}",
    )
ax.set_yscale("log")
ax.set_xlabel(g.window.attrs["long_name"])
ax.set_ylabel("|Z| [mm]")
ax.legend(fontsize="x-small")
ax.set_title("filled: the windows of the linear fit")
fig.tight_layout()
