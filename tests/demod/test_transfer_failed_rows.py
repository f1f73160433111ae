"""Failed rows carry no inf: an unidentifiable run (the excitation exactly on a lap harmonic)
gives NaN amplitudes and errors with its reason, in the row and in its CSV."""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd

from washfit.demod.transfer import analyze_run


def test_unidentifiable_row_has_nan_not_inf_and_says_why(stage_run):
    k = 16 * 2 * np.pi / 5.0  # the imposed trajectory exactly on the 16th lap harmonic
    ds = stage_run("imposed_flat", k=k, seed=5, lap_amp=0.05)
    row = analyze_run(ds, tier="accurate")
    assert row["status"] == "failed" and "unidentifiable" in row["reason"]
    for key in ("F_re", "F_im", "F_stderr", "ref_re", "ref_im", "ref_stderr", "H_re", "H_stderr"):
        assert math.isnan(row[key]), (key, row[key])
    numbers = {k: v for k, v in row.items() if isinstance(v, (float, np.floating))}
    assert not any(math.isinf(v) for v in numbers.values()), numbers
    # What a lab user opens: the CSV has empty cells there, never "inf".
    buf = io.StringIO()
    pd.DataFrame([row]).to_csv(buf, index=False)
    back = pd.read_csv(io.StringIO(buf.getvalue()))
    assert not np.isinf(back.select_dtypes("number").to_numpy()).any()
    assert back["F_stderr"].isna().all() and back["ref_stderr"].isna().all()
    # The run itself is still described (omega and periods are known).
    assert row["omega"] == k * 0.3 and row["n_periods"] > 50
