"""python -m benchmarks.randeff --quick: one seed set stored, scored, and its page written."""

import json

import pandas as pd

from benchmarks import randeff


def test_quick_run_stores_its_seed_set_and_writes_the_page(tmp_path, capsys):
    assert randeff.main(["--quick", "--campaigns", "1", "--out", str(tmp_path)]) == 0
    data = tmp_path / "data" / "randeff_seeds"
    assert sorted(p.name for p in data.iterdir()) == ["seed5000.csv", "seed5000.json"]
    frame = pd.read_csv(data / "seed5000.csv")
    # 1 campaign per condition x 4 routes x 7 constants, every route fitted
    assert len(frame) == 2 * 4 * 7 and frame["error"].isna().all()
    on = frame[frame["sand"] == "on"]
    assert set(on["pooling"]) == {"random_effects", "weighted"}
    chi = on[(on["name"] == "chi") & (on["pooling"] == "random_effects")]
    assert (chi["spread_truth"] == 0.02).all() and (chi["spread"] > 0).all()
    assert (frame.loc[frame["sand"] == "off", "spread_truth"].fillna(0) == 0).all()
    stored = json.loads((data / "seed5000.json").read_text())
    assert stored["settings"]["seed"] == 5000 and stored["provenance"]["commit"]
    page = json.loads((tmp_path / "random_effects_coverage.json").read_text())
    assert {r["pooling"] for r in page["results"]["summary"]} == {"random_effects", "weighted"}
    assert page["results"]["settings"]["sets"][0]["file"] == "seed5000.csv"
    md = (tmp_path / "random_effects_coverage.md").read_text()
    assert "## sand variation on" in md and "RMS error of the random-effects route" in md
    assert "| 5000 / 1005000 | 1 |" in md and "simulated the set of seed 5000" in md
    assert "random_effects_coverage.md" in capsys.readouterr().out
