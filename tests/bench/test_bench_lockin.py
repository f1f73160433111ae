"""``washfit bench lockin``: its figures are measured (efficiency checked, speed only printed)."""

from __future__ import annotations

import json

from washfit.cli import main


def test_bench_lockin_quick_writes_measured_figures(tmp_path, capsys):
    out = tmp_path / "lockin.json"
    assert (
        main(
            [
                "bench",
                "lockin",
                "--samples",
                "262144",
                "--repeat",
                "1",
                "--trials",
                "60",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "samples/s per channel" in text and "rms/CRB" in text
    r = json.loads(out.read_text())
    tp = r["throughput"]
    assert all(tp[k] > 0 for k in ("fast_float64", "fast_float32", "accurate", "naive_x_at_exp"))
    eff = r["efficiency"]
    assert eff["white"]["fast"]["rms_over_crb"] < 1.3
    assert eff["drift_lap_coloured"]["accurate"]["rms_over_crb"] < 1.3
    # The plain DFT is visibly biased by drift and lap disturbance; the accurate tier is not.
    assert eff["drift_lap_coloured"]["fast"]["bias_over_crb"] > 0.8
    assert eff["drift_lap_coloured"]["accurate"]["bias_over_crb"] < 0.5
