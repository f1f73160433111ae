"""washfit bench randeff --quick: the smoke run (the full bench is run by hand, see README)."""

import json

import pandas as pd

from washfit.cli import main


def test_quick_bench_writes_scored_tables(tmp_path, capsys):
    assert main(["bench", "randeff", "--quick", "--campaigns", "1", "--out", str(tmp_path)]) == 0
    frame = pd.read_csv(tmp_path / "bench_randeff_quick.csv")
    # 1 campaign per condition x 4 routes x 7 constants, every route fitted
    assert len(frame) == 2 * 4 * 7 and frame["error"].isna().all()
    on = frame[frame["sand"] == "on"]
    assert set(on["pooling"]) == {"random_effects", "weighted"}
    chi = on[(on["name"] == "chi") & (on["pooling"] == "random_effects")]
    assert (chi["spread_truth"] == 0.02).all() and (chi["spread"] > 0).all()
    assert (frame.loc[frame["sand"] == "off", "spread_truth"].fillna(0) == 0).all()
    summary = json.loads((tmp_path / "bench_randeff_quick.json").read_text())["summary"]
    assert {r["pooling"] for r in summary} == {"random_effects", "weighted"}
    md = (tmp_path / "bench_randeff_quick.md").read_text()
    assert "## sand variation on" in md and "RMS error of the random-effects route" in md
    assert "bench_randeff_quick.md" in capsys.readouterr().out
