"""The ladder estimator in its hard regime (benchmarks.ladder.HARD_CELLS): rung errors comparable
to |sigma| near v_c, replicates, uneven spacing, beds read through a noise floor, a curved
sigma(v). The target is a coverage of 0.68 +- 0.05 and |bias| <= 0.3 half-width, judged on the
study's page (2000 ladders a cell); here 800 ladders a cell, so the coverage window is widened by
two binomial standard errors of 800 ladders (0.033)."""

import zlib

import pytest

from benchmarks.ladder import HARD_CELLS, score_hard


@pytest.mark.parametrize("cell", list(HARD_CELLS))
def test_every_hard_cell_covers_68_percent_without_bias(cell):
    r = score_hard(HARD_CELLS[cell], 800, seed=zlib.crc32(cell.encode()))
    assert 0.63 - 0.033 <= r["coverage"] <= 0.73 + 0.033, r
    assert abs(r["bias_over_half_width"]) <= 0.3, r


def test_the_old_rule_failed_the_replicated_cell():
    # Keeping the run with the largest sigma at a rung, and the lowest sign change (the previous
    # rule), biases v_c low on three replicates a rung; pooling does not.
    import numpy as np

    from benchmarks.ladder import hard_ladder
    from washfit.free.ladder import ladder_critical_velocity

    rng = np.random.default_rng(5)
    cell = HARD_CELLS["three replicates, errors 0.06"]
    picked, pooled = [], []
    for _ in range(400):
        v, s, e = hard_ladder(cell, rng)
        vs = np.unique(v)
        best = np.array([s[v == x].max() for x in vs])
        up = np.flatnonzero((best[:-1] < 0) & (best[1:] >= 0))
        if up.size:
            i = up[0]
            picked.append(vs[i] - best[i] * (vs[i + 1] - vs[i]) / (best[i + 1] - best[i]))
        pooled.append(ladder_critical_velocity(v, s, e)["v_c"])
    assert np.nanmedian(picked) < 0.97 and abs(np.nanmedian(pooled) - 1.0) < 0.01
