"""python -m benchmarks.randeff --pool-only: stored seed sets scored as one table."""

import json

import numpy as np
import pandas as pd
import pytest

from benchmarks.randeff import ROUTES, SCORED, main, per_set_windows, pool_tables, stored_sets
from washfit.core.errors import ConfigError


def _table(seeds, rng, noise=0.15):
    # Records shaped like campaign_records': one row per (campaign, route, constant)
    rows = []
    for sand, offset in (("on", 0), ("off", 1_000_000)):
        for seed in seeds:
            for fit, pooling in ROUTES:
                for name in SCORED:
                    z = rng.standard_normal()
                    rows.append(
                        {
                            "seed": seed + offset,
                            "sand": sand,
                            "fit": fit,
                            "pooling": pooling,
                            "name": name,
                            "value": 1.0 + 0.1 * z,
                            "stderr": 0.1,
                            "truth": 1.0,
                            "z": z,
                            "spread": 0.0,
                            "spread_truth": 0.0,
                            "error": "",
                            "time_fit": 0.1,
                        }
                    )
    return pd.DataFrame(rows)


def _write(folder, frame, noise=0.15):
    # A stored seed set: seed<first seed>.csv and its .json (settings, provenance)
    folder.mkdir(parents=True, exist_ok=True)
    seed = int(frame.loc[frame["sand"] == "on", "seed"].min())
    frame.to_csv(folder / f"seed{seed}.csv", index=False)
    prov = {"commit": "abc", "date": "2026-12-20T10:00:00+00:00", "load_start": [1.0, 2.0, 3.0]}
    side = {"settings": {"noise": noise, "seed": seed}, "provenance": prov}
    (folder / f"seed{seed}.json").write_text(json.dumps(side))
    return folder / f"seed{seed}.csv"


def test_pooled_coverage_is_over_every_campaign(tmp_path, capsys):
    rng = np.random.default_rng(3)
    a, b = _table(range(200, 250), rng), _table(range(100, 130), rng)
    seeds = tmp_path / "data" / "randeff_seeds"
    paths = [_write(seeds, a), _write(seeds, b)]
    assert stored_sets(seeds) == paths[::-1]  # by seed
    assert main(["--pool-only", "--out", str(tmp_path)]) == 0
    page = json.loads((tmp_path / "random_effects_coverage.json").read_text())
    summary = pd.DataFrame(page["results"]["summary"])
    both = pd.concat([a, b])
    for (sand, fit, pooling, name), g in both.groupby(["sand", "fit", "pooling", "name"]):
        row = summary[
            (summary["sand"] == sand)
            & (summary["fit"] == fit)
            & (summary["pooling"] == pooling)
            & (summary["name"] == name)
        ].iloc[0]
        assert row["n"] == 80
        assert row["coverage"] == pytest.approx(np.mean(np.abs(g["z"]) < 1))
        assert row["rms_z"] == pytest.approx(np.sqrt(np.mean(g["z"] ** 2)))
    md = (tmp_path / "random_effects_coverage.md").read_text()
    assert "80 simulated campaigns with the sand's run-to-run variation and 80 without" in md
    assert "| 100 / 1000100 | 30 | abc |" in md and "| 200 / 1000200 | 50 | abc |" in md
    assert "simulated nothing and scored the stored sets" in md
    assert not (seeds / "seed5000.csv").exists()  # --pool-only simulates nothing
    assert "random_effects_coverage.md" in capsys.readouterr().out


def test_pool_refuses_a_campaign_counted_twice(tmp_path):
    rng = np.random.default_rng(4)
    paths = [
        _write(tmp_path / "a", _table(range(100, 110), rng)),
        _write(tmp_path / "b", _table(range(105, 115), rng)),
    ]
    with pytest.raises(ConfigError, match="seed 105 .* more than one"):
        pool_tables(paths)


def test_pool_refuses_mixed_settings_and_foreign_files(tmp_path):
    rng = np.random.default_rng(5)
    paths = [
        _write(tmp_path / "a", _table(range(100, 110), rng)),
        _write(tmp_path / "b", _table(range(200, 210), rng), noise=0.3),
    ]
    with pytest.raises(ConfigError, match="different noise"):
        pool_tables(paths)
    other = tmp_path / "other.csv"
    pd.DataFrame({"seed": [1], "z": [0.0]}).to_csv(other, index=False)
    with pytest.raises(ConfigError, match="other.csv: not a seed set of this study"):
        pool_tables([other])
    one_sided = _table(range(300, 305), rng)
    one_sided = one_sided[~((one_sided["sand"] == "off") & (one_sided["seed"] == 1_000_300))]
    with pytest.raises(ConfigError, match="unequal numbers"):
        pool_tables([_write(tmp_path / "c", one_sided)])
    with pytest.raises(ConfigError, match="no stored seed set"):
        pool_tables([])


def _fixed(seeds, zs):
    # every (route, constant) of campaign i gets z = zs[i]
    rows = []
    for sand, offset in (("on", 0), ("off", 1_000_000)):
        for seed, z in zip(seeds, zs):
            for fit, pooling in ROUTES:
                for name in SCORED:
                    rows.append(
                        {
                            "seed": seed + offset,
                            "sand": sand,
                            "fit": fit,
                            "pooling": pooling,
                            "name": name,
                            "value": 1.0 + z,
                            "stderr": 1.0,
                            "truth": 1.0,
                            "z": z,
                            "spread": 0.0,
                            "spread_truth": 0.0,
                            "error": "",
                            "time_fit": 0.1,
                        }
                    )
    return pd.DataFrame(rows)


def test_per_set_cells_outside_the_windows_against_the_binomial():
    from scipy import stats

    narrow = _fixed(range(30), [0.1] * 30)  # coverage 1, RMS z 0.1: both out
    calibrated = _fixed(range(100, 150), [0.5, -0.5] * 17 + [1.6, -1.6] * 8)  # 0.68 · 0.995: in
    w = per_set_windows([narrow, calibrated])
    assert w["cells"] == 2 * 2 * len(SCORED)
    assert w["coverage_outside"] == w["rms_z_outside"] == 2 * len(SCORED)
    p = stats.norm.cdf(1) - stats.norm.cdf(-1)

    def outside(n):
        k = np.arange(n + 1)
        return stats.binom.pmf(k, n, p)[np.abs(k / n - p) > 0.05].sum()

    assert w["expected_outside"] == pytest.approx(
        2 * len(SCORED) * (outside(30) + outside(50)), abs=0.01
    )
    assert w["campaigns_per_set"] == [30, 50]
