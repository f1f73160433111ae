"""
Profile scans of two sands compared
===================================

``washfit profiles`` analyses profilometer scans of the track (one file per lap, listed by a
manifest). washfit ships no lab scans; its simulator writes scans with a known ripple, so here
two experiments stand for two sands (1520 and 1740 kg m⁻³, a column of the manifest), their
ripples of different wavelength and growth. ``open_results(OUT).spectra`` holds every scan's
mode spectrum (dims ``scan`` × ``mode``: k, ``|A_j|``, phase, noise floor); series.csv holds
what washfit measured per experiment: the dominant mode, σ per lap, the track's fixed modes.
"""

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import washfit
from washfit.campaign.profiles import run_profiles
from washfit.records.display import value_pm
from washfit.simulate.scans import ScanSeriesSpec, write_scan_campaign

tmp = tempfile.TemporaryDirectory(prefix="washfit-sands-")
folder = Path(tmp.name)
sands = {"sand1520": (12, 0.045), "sand1740": (9, 0.025)}  # series: (ripple mode j, sigma)
specs = [
    ScanSeriesSpec(
        series=name,
        mode=j,
        sigma=s,
        laps=(4, 8, 12, 16),
        n_points=3000,
        velocity=1.0,
        plow_mass=0.25,
    )
    for name, (j, s) in sands.items()
]
write_scan_campaign(folder / "scans", specs, seed=3)
manifest = pd.read_csv(folder / "scans" / "scans_manifest.csv")
manifest["sand_density"] = manifest["file"].str.slice(4, 8).astype(float)  # a manifest column
manifest.to_csv(folder / "scans" / "scans_manifest.csv", index=False)
run_profiles([folder / "scans"], folder / "out", report=False)

sp = washfit.open_results(folder / "out").spectra
series = pd.read_csv(folder / "out" / "series.csv").set_index("series")
tmp.cleanup()  # the Dataset and the table are in memory
series[["sand_density", "dominant_mode", "wavelength_last", "sigma_mode", "sigma_mode_stderr"]]

# %%
# Left: the last scan's spectrum of each sand, its noise floor dotted (the peaks at j = 1 and 3
# are the track's own unevenness, the same in both). Right: the dominant mode's amplitude per
# lap, with σ as washfit measured it.
fig, (ax_s, ax_g) = plt.subplots(1, 2, figsize=(8.5, 3.6))
for name in sands:
    one = sp.where(sp.series == name, drop=True)
    last = one.isel(scan=int(np.argmax(one.lap.values)))
    (line,) = ax_s.plot(last.k, last.amplitude * 1e3, lw=0.9, label=f"{name}, lap {int(last.lap)}")
    ax_s.axhline(float(last.noise_floor) * 1e3, color=line.get_color(), ls=":", lw=0.8)
    s = series.loc[name]
    amp = one.amplitude.sel(mode=int(s.dominant_mode))
    ax_g.plot(
        one.lap,
        amp * 1e3,
        "o-",
        color=line.get_color(),
        label=f"{name}: λ = {s.wavelength_last:.3f} m, "
        f"σ = {value_pm(s.sigma_mode, s.sigma_mode_stderr)}",
    )
ax_s.set_xlim(0, 60)
ax_s.set_xlabel("k [m-1]")
ax_s.set_ylabel("|A_j| [mm]")
ax_s.set_yscale("log")
ax_s.legend(fontsize="x-small")
ax_g.set_yscale("log")
ax_g.set_xlabel("lap")
ax_g.set_ylabel("|A_j| of the dominant mode [mm]")
ax_g.legend(fontsize="x-small")
fig.tight_layout()
