"""Start-up: ``washfit --version`` and ``--help`` import no numerical library, and each subcommand's
``--help`` imports only what its parser needs (issue 18). What is imported is checked, in a fresh
interpreter; how long it takes is measured by hand, never asserted."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The libraries that cost start-up time (numpy alone ~0.1 s, pandas + xarray + lmfit ~0.5 s).
HEAVY = ("numpy", "scipy", "pandas", "xarray", "lmfit", "matplotlib", "jsonschema", "nptdms",
         "netCDF4", "dask", "distributed")

PROBE = r"""
import json, sys
from washfit.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(json.loads(os.environ["HEAVY"])))
print(json.dumps({"code": code, "heavy": heavy}))
"""


def _imports(*argv):
    env = dict(os.environ, PYTHONPATH=str(ROOT), HEAVY=json.dumps(HEAVY))
    out = subprocess.run([sys.executable, "-c", "import os\n" + PROBE, *argv], env=env,
                         capture_output=True, text=True, check=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [("--version",), ("--help",), ()])
def test_top_level_imports_no_numerical_library(argv):
    got = _imports(*argv)
    assert got["heavy"] == [], f"washfit {' '.join(argv)} imported {got['heavy']}"
    assert got["code"] in (0, 2)


@pytest.mark.parametrize("command", ["inspect", "convert", "validate", "simulate", "analyze",
                                     "profiles", "stability", "design", "report"])
def test_subcommand_help_imports_no_numerical_library(command):
    got = _imports(command, "--help")
    assert got["code"] == 0
    assert got["heavy"] == [], f"washfit {command} --help imported {got['heavy']}"


def test_bench_help_lists_every_benchmark():
    # bench registers its benchmark modules (numpy, pandas) only when it is the command.
    from washfit.bench import BENCHES

    out = subprocess.run([sys.executable, "-m", "washfit", "bench", "--help"],
                         env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True,
                         text=True, check=True, timeout=120).stdout
    for name in BENCHES:
        assert f"    {name}" in out


def test_analyze_choices_are_the_runners():
    # The constants moved out of the runner are the ones it validates against.
    from washfit.campaign import choices, executors, runner
    from washfit.tiers import TIERS

    assert choices.TIERS == TIERS == runner.TIERS
    assert choices.EXECUTORS is executors.EXECUTORS
    assert choices.FAIL_ON is runner.FAIL_ON
    with pytest.raises(ValueError, match="fail-on"):
        runner.exit_status({}, "bogus")
