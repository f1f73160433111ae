"""The command line's frame: parser, version, usage errors."""

import subprocess
import sys

import washfit
from washfit.cli import main


def test_version_matches_package(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert washfit.__version__ in capsys.readouterr().out


def test_no_command_is_a_usage_error():
    assert main([]) == 2


def test_module_entry_point_runs():
    out = subprocess.run(
        [sys.executable, "-m", "washfit", "--version"], capture_output=True, text=True, check=False
    )
    assert out.returncode == 0 and washfit.__version__ in out.stdout
