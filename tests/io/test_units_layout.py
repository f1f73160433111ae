"""Units of layouts and logbooks (washfit.io.units, washfit.core.units), the .mat readers and
the layout proposal of ``washfit inspect --suggest-layout``."""

import math
from fractions import Fraction

import numpy as np
import pytest

from washfit.cli import main
from washfit.core.errors import RunFormatError
from washfit.core.units import header_parts
from washfit.io.layout import LayoutError, load_layout
from washfit.io.mat import mat_variables
from washfit.io.suggest import lap_pulse_evidence, oscillation_fraction
from washfit.io.units import convert, factor_to, parse_unit
from washfit.profiles.units import header_unit


@pytest.mark.parametrize(
    "unit, factor, dims",
    [
        ("km h-1", Fraction(5, 18), {"m": 1, "s": -1}),
        ("m/s", 1, {"m": 1, "s": -1}),
        ("mm s^-1", Fraction(1, 1000), {"m": 1, "s": -1}),
        ("m s⁻¹", 1, {"m": 1, "s": -1}),
        ("g", Fraction(1, 1000), {"kg": 1}),
        ("mV", Fraction(1, 1000), {"V": 1}),
        ("Hz", 1, {"s": -1}),
        ("cm-1", 100, {"m": -1}),
        ("kg m-1 s-1", 1, {"kg": 1, "m": -1, "s": -1}),
        ("deg", math.pi / 180, {"rad": 1}),
        ("Newtons", 1, {"kg": 1, "m": 1, "s": -2}),
        ("Millimeters", 1e-3, {"m": 1}),
    ],
)
def test_parse_unit(unit, factor, dims):
    f, d = parse_unit(unit)
    assert d == dims
    assert float(f) == pytest.approx(float(factor), rel=1e-15)


def test_unknown_and_mismatched_units():
    assert parse_unit("furlong") is None and parse_unit("m/") is None
    assert factor_to("g", "m s-1") == (None, "'g' is kg, not m s-1 like 'm s-1'")
    assert factor_to("km h-1", "m s-1")[0] == Fraction(5, 18)


def test_decimal_conversions_are_exact():
    # 2.16 km/h is 0.6 m/s to the last bit (float arithmetic gives 0.6000000000000001).
    assert 2.16 * (1000 / 3600) != 0.6
    assert convert("2.16", factor_to("km h-1", "m s-1")[0]) == 0.6
    assert convert("580", factor_to("g", "kg")[0]) == 0.58
    assert convert("14.5", factor_to("cm", "m")[0]) == 0.145
    assert convert("45", factor_to("deg", "degree")[0]) == 45.0


def test_header_parts_shared_with_the_profile_scans():
    def known(u):
        return parse_unit(u) is not None

    assert header_parts("velocity [km h-1]") == ("velocity", "km h-1")
    assert header_parts("sand [g]") == ("sand", "g")
    assert header_parts("frequency (Hz)") == ("frequency", "Hz")
    assert header_parts("file") == ("file", None)
    assert header_parts("run_id", accept=known) == ("run_id", None)
    assert header_parts("Force 1 [mV]", accept=known) == ("Force 1", "mV")
    # The profile scans read their headers with the same parser.
    assert header_unit("position [mm]") == 1e-3 and header_unit("h_mm") == 1e-3
    assert header_unit("X(cm)") == 1e-2 and header_unit("height") is None


def test_mat_variables_flatten_structs(tmp_path):
    import scipy.io

    p = tmp_path / "r.mat"
    scipy.io.savemat(p, {"t": np.arange(5.0), "s": {"a": 2.0, "name": "x"}, "c": np.array([1.5])})
    got = mat_variables(p)
    np.testing.assert_array_equal(got["t"], np.arange(5.0))
    assert got["s.a"] == 2.0 and got["s.name"] == "x" and got["c"] == 1.5


def test_mat_v73_and_garbage_refused(tmp_path):
    p = tmp_path / "r.mat"
    p.write_bytes(b"MATLAB 7.3 MAT-file, Platform: x" + b"\0" * 200)
    with pytest.raises(RunFormatError, match="v7.3.*-v7"):
        mat_variables(p)
    p.write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(RunFormatError, match="cannot be read as a MATLAB .mat file"):
        mat_variables(p)


def test_mat_run_without_washfit_structs_points_to_a_layout(tmp_path):
    import scipy.io

    from washfit.io import read_run

    p = tmp_path / "lab.mat"
    scipy.io.savemat(p, {"t": np.arange(10.0), "F1": np.ones(10)})
    with pytest.raises(RunFormatError, match="struct 'properties'.*--suggest-layout"):
        read_run(p)


def test_evidence_functions():
    t = np.arange(5000) * 0.01
    pulses = np.where(((t + 5.0) % 10.0) < 0.03, 5.0, 0.0)  # at t = 5, 15, ... 45 s
    assert lap_pulse_evidence(pulses) == 5
    rng = np.random.default_rng(1)
    dropouts = np.where(rng.random(t.size) < 0.002, 10.0, 0.2)  # at random: not laps
    assert lap_pulse_evidence(dropouts) is None
    assert lap_pulse_evidence(np.sin(t)) is None
    sine = 2.0 * np.sin(2 * np.pi * 0.3 * t + 0.4) + 1.0
    assert oscillation_fraction(sine, 0.3, 0.01) == pytest.approx(1.0, abs=1e-9)
    noisy = sine + 2.0 * rng.standard_normal(t.size)
    assert oscillation_fraction(noisy, 0.3, 0.01) == pytest.approx(2.0 / (2.0 + 4.0), rel=0.1)


def test_suggest_layout_proposes_what_the_samples_show(repo_root, tmp_path, capsys):
    folder = repo_root / "synthetic_data" / "foreign_campaign"
    run = next(p for p in sorted(folder.iterdir()) if p.suffix == ".mat")
    status = main(
        ["inspect", str(run), "--suggest-layout", "--logbook", str(folder / "logbook.csv")]
    )
    text = capsys.readouterr().out
    assert status == 0 and "PROPOSAL" in text and "proposal = true" in text
    lap = text.index("[channels.lap_index]")
    assert text[lap:].splitlines()[1] == 'mat = "TOUR"'  # the lap pulses
    stage = text.index("[channels.stage_command]")
    assert text[stage:].splitlines()[1] == 'mat = "Y"'  # the imposed trajectory
    assert "[channels.force_a]" not in text  # no evidence tells the forces apart
    assert 'mat = "t"' in text  # the time
    # A proposal is refused until a person confirms it.
    p = tmp_path / "proposal.toml"
    p.write_text(text)
    with pytest.raises(LayoutError, match=r"line \d+ \[layout.proposal\].*still a proposal"):
        load_layout(p)
