"""The report's constants section: a Student-t error says so, and each law's lack of fit is a
table of its own."""

from washfit.records.results import Constants
from washfit.report.tables import lack_of_fit_rows, paper_comparison

LACK = {
    "H_law": {
        "Q": 43.3,
        "df": 54,
        "p_value": 0.85,
        "alpha": 0.05,
        "inflated": False,
        "inflation": "none",
        "stderr_factor": {"B0": 1.0},
        "constants": ["B0", "C0", "v0", "P"],
    },
    "omega_c_law": {
        "Q": 14.2,
        "df": 3,
        "p_value": 0.0026,
        "alpha": 0.05,
        "inflated": True,
        "inflation": "tau2 between the points (REML), modified Hartung-Knapp error with t on 3 df",
        "stderr_factor": {"C0": 1.8, "v0": 2.1},
        "constants": [],
    },
}


def _constants():
    return Constants.from_json(
        {
            "chi": {"value": 0.8, "stderr": 0.01, "df": 4, "interval_68": [0.7886, 0.8114]},
            "mu": {"value": 0.56, "stderr": 0.01, "df": None},
            "laws": {"lack_of_fit": LACK},
        }
    )


def test_a_t_error_is_named_and_counted_at_its_1sigma_width():
    rows, _ = paper_comparison(_constants())
    by = {r[0]: r for r in rows}
    assert by["chi"][2] == "0.800 ± 0.010 (t, 4 df)"
    assert by["mu"][2] == "0.560 ± 0.010"
    # chi: -0.1 / hypot(0.01 t_4(0.8413), 0.05) = -1.95 sigma (-1.96 with a normal error)
    assert by["chi"][5] == "-1.9σ"


def test_lack_of_fit_rows():
    rows, cls = lack_of_fit_rows(_constants())
    assert [r[1] for r in rows] == ["43.3 on 54", "14.2 on 3"]
    assert rows[0][3] == "not widened" and rows[0][4] == "B0, C0, v0, P"
    assert rows[1][3].startswith("widened: tau2 between the points (REML)")
    assert "C0 ×1.8" in rows[1][3] and "v0 ×2.1" in rows[1][3]
    assert rows[1][4].startswith("check")
    assert cls == ["", "warn"]
    assert lack_of_fit_rows(Constants.from_json({}))[0] == []
