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
HEAVY = (
    "numpy",
    "scipy",
    "pandas",
    "xarray",
    "lmfit",
    "matplotlib",
    "jsonschema",
    "nptdms",
    "netCDF4",
    "dask",
    "distributed",
)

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
    out = subprocess.run(
        [sys.executable, "-c", "import os\n" + PROBE, *argv],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [("--version",), ("--help",), ()])
def test_top_level_imports_no_numerical_library(argv):
    got = _imports(*argv)
    assert got["heavy"] == [], f"washfit {' '.join(argv)} imported {got['heavy']}"
    assert got["code"] in (0, 2)


@pytest.mark.parametrize(
    "command",
    [
        "inspect",
        "convert",
        "validate",
        "simulate",
        "analyze",
        "profiles",
        "stability",
        "design",
        "report",
    ],
)
def test_subcommand_help_imports_no_numerical_library(command):
    got = _imports(command, "--help")
    assert got["code"] == 0
    assert got["heavy"] == [], f"washfit {command} --help imported {got['heavy']}"


def test_bench_help_lists_every_benchmark():
    # bench registers its benchmark modules (numpy, pandas) only when it is the command.
    from washfit.bench import BENCHES

    out = subprocess.run(
        [sys.executable, "-m", "washfit", "bench", "--help"],
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout
    for name in BENCHES:
        assert f"    {name}" in out


def test_analyze_choices_are_the_runners():
    # The constants moved out of the runner are the ones it validates against.
    from washfit.campaign import choices, executors, runner
    from washfit.core.tiers import TIERS

    assert choices.TIERS == TIERS == runner.TIERS
    assert choices.EXECUTORS is executors.EXECUTORS
    assert choices.FAIL_ON is runner.FAIL_ON
    with pytest.raises(ValueError, match="fail-on"):
        runner.exit_status({}, "bogus")


def test_native_thread_pools_default_to_one_and_respect_the_user():
    from washfit.campaign.executors import THREAD_ENV
    from washfit.cli import native_threads_default

    env = {"OPENBLAS_NUM_THREADS": "4"}
    native_threads_default(env)
    assert env["OPENBLAS_NUM_THREADS"] == "4"
    assert all(env[name] == "1" for name in THREAD_ENV if name != "OPENBLAS_NUM_THREADS")


def test_a_command_runs_with_one_native_thread_before_numpy_loads(tmp_path):
    # numpy's OpenBLAS reads its pool size when it loads: the command line must set it first.
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    env["PYTHONPATH"] = str(ROOT)
    code = (
        "import sys\nfrom washfit.cli import main\nmain(['validate', sys.argv[1]])\n"
        "import ctypes, numpy\nfrom washfit.campaign.executors import _loaded_openblas\n"
        "lib = ctypes.CDLL(_loaded_openblas()[0])\n"
        "get = next(getattr(lib, n) for n in ('scipy_openblas_get_num_threads64_',\n"
        "           'scipy_openblas_get_num_threads', 'openblas_get_num_threads64_',\n"
        "           'openblas_get_num_threads') if hasattr(lib, n))\n"
        "print(get())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "none.tdms")],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.stdout.strip().splitlines()[-1] == "1", out.stderr
    # bench's parser imports numpy while the command line is built: set before that too.
    bench = code.replace("main(['validate', sys.argv[1]])", "main(['bench', '--bogus'])")
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            bench.replace("main(", "try: main(", 1).replace(
                "])\n", "])\nexcept SystemExit: pass\n", 1
            ),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.stdout.strip().splitlines()[-1] == "1", out.stderr
