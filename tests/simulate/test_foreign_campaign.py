"""The shipped foreign example campaign (another lab's layout): regenerated from its config, and
read with its own layout file and logbook; the .mat writer is reproducible."""

from __future__ import annotations

import numpy as np

from washfit.cli import main
from washfit.io.layout import load_layout, read_mapped
from washfit.io.logbook import campaign_files
from washfit.io.sources import read_source

ADC_STEP_MV = 20.0 / 2**16 * 1000  # one step of the rig's 16-bit +-10 V ADC [mV]


def test_foreign_campaign_regenerates_from_its_config(repo_root, tmp_path):
    shipped = repo_root / "synthetic_data" / "foreign_campaign"
    config = repo_root / "synthetic_data" / "foreign_campaign.toml"
    assert main(["simulate", str(config), "--out", str(tmp_path), "--foreign", "--quiet"]) == 0
    names = sorted(p.name for p in shipped.iterdir())
    assert names == sorted(p.name for p in tmp_path.iterdir())
    for name in ("layout.toml", "logbook.csv"):
        assert (tmp_path / name).read_bytes() == (shipped / name).read_bytes(), name
    for name in names:
        if name.endswith((".tdms", ".csv", ".mat")) and name != "logbook.csv":
            a, b = read_source(shipped / name), read_source(tmp_path / name)
            assert a.signals.keys() == b.signals.keys() and a.properties == b.properties
            for key, sig in a.signals.items():
                # Another CPU may flip the odd sample by one ADC step (as for example_campaign).
                diff = np.abs(sig.values - b.signals[key].values)
                assert np.all(diff <= ADC_STEP_MV * 1.001 + 1e-9), (name, key)
                assert np.mean(diff > 0) <= 1e-2, (name, key)
    size = sum(p.stat().st_size for p in shipped.iterdir())
    assert size < 4e6  # shipped in the repository: small


def test_foreign_mat_files_are_reproducible(repo_root, tmp_path):
    # scipy.io.savemat dates its header; the writer fixes it, so a rerun gives the same bytes.
    config = repo_root / "synthetic_data" / "foreign_campaign.toml"
    for out in ("a", "b"):
        main(["simulate", str(config), "--out", str(tmp_path / out), "--foreign", "--quiet"])
    mats = sorted((tmp_path / "a").glob("*.mat"))
    assert mats
    for p in mats:
        assert p.read_bytes() == (tmp_path / "b" / p.name).read_bytes()
        assert p.read_bytes().startswith(b"MATLAB 5.0 MAT-file, written by washfit")


def test_shipped_foreign_campaign_reads_with_its_layout(repo_root):
    folder = repo_root / "synthetic_data" / "foreign_campaign"
    layout = load_layout(folder / "layout.toml")
    book, files = campaign_files(folder / "logbook.csv", layout)
    assert {f.suffix for f in files} == {".tdms", ".csv", ".mat"}
    ds = read_mapped(files[0], layout, book)
    assert ds.attrs["velocity"] == 0.3  # 1.08 km h-1 in the logbook
    assert ds.attrs["plowed_mass"] == 0.58  # 580 g
    assert ds.attrs["track_length"] == 5.0  # 500 cm in the layout
