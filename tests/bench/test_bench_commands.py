"""``washfit bench``: the benches a user runs to choose a tier, and only those."""

import os
import subprocess
import sys
from pathlib import Path

from washfit.bench import BENCHES

ROOT = Path(__file__).resolve().parents[2]
#: Validation studies, run from benchmarks/ at the repository's root, not by washfit bench.
STUDIES = ("randeff", "growth", "ladder", "design", "scale")


def test_bench_help_lists_the_user_benches_only():
    out = subprocess.run(
        [sys.executable, "-m", "washfit", "bench", "--help"],
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout
    listed = {line.split()[0] for line in out.splitlines() if line.startswith("    ")}
    assert set(BENCHES) <= listed
    assert not listed & set(STUDIES), sorted(listed & set(STUDIES))


def test_every_bench_module_is_in_the_package_and_no_study_is():
    here = {p.stem for p in (ROOT / "washfit" / "bench").glob("*.py")} - {"__init__"}
    assert here == set(BENCHES)
    assert {p.stem for p in (ROOT / "benchmarks").glob("*.py")} >= set(STUDIES)
