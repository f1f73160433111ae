"""The layout of docs/architecture.md, checked on the source: one package per stage, no circle.

Each module's stage is its package (``washfit.laws.fit`` is in ``laws``); the order of the stages
is ``washfit.STAGES``. Imports are parsed with :mod:`ast`, nested ones included, by the same
functions that draw docs/architecture.md (``docs/_ext/architecture.py``), so the page and the
rules cannot drift.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("architecture", ROOT / "docs/_ext/architecture.py")
A = importlib.util.module_from_spec(_spec)
sys.modules["architecture"] = A  # its dataclass looks its module up there
_spec.loader.exec_module(A)

MODULES = A.modules()
GRAPH = A.package_graph(MODULES)
ORDER = [name for name, _ in A.stages()]


def _where(uses):
    return ", ".join(f"{m}:{imp.line} imports {imp.name}" for m, imp in uses[:3])


def test_every_package_is_a_stage():
    packages = {A.package_of(m) for m in MODULES} - {None}
    assert sorted(packages - set(ORDER)) == [], "add the package to washfit.STAGES"
    assert sorted(set(ORDER) - packages) == [], "washfit.STAGES names a package that is gone"


def test_no_module_is_left_at_the_top_level():
    # washfit/ holds its stage packages only, besides __init__ (STAGES, open_results) and __main__.
    top = sorted(p.name for p in A.PACKAGE.glob("*.py"))
    assert top == ["__init__.py", "__main__.py"]


def test_no_circle_between_packages():
    graph = {p: set(d) for p, d in GRAPH.items()}
    circles = A.cycles(graph)
    detail = []
    for c in circles:
        path = A.shortest_cycle(graph, c)
        detail.append(" -> ".join(path))
        detail += [f"  {a} -> {b}: {_where(GRAPH[a][b])}" for a, b in itertools.pairwise(path)]
    assert circles == [], "import circle between packages:\n" + "\n".join(detail)


@pytest.mark.parametrize("package", ORDER)
def test_a_package_imports_only_stages_below_it(package):
    bad = [
        f"{package} -> {dep} ({_where(uses)})"
        for dep, uses in GRAPH.get(package, {}).items()
        if ORDER.index(dep) > ORDER.index(package)
    ]
    assert bad == [], (
        "imports a later stage (reorder washfit.STAGES or move the code):\n" + "\n".join(bad)
    )


def test_the_checks_see_a_deliberate_circle_and_a_nested_import(tmp_path):
    # A circle hidden in a nested import: report.figures importing campaign inside a function.
    pkg = tmp_path / "washfit"
    for sub in ("report", "campaign"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "report" / "figures.py").write_text(
        "def f():\n    from washfit.campaign import runner\n"
    )
    (pkg / "campaign" / "runner.py").write_text("from washfit.report import figures\n")
    graph = A.package_graph(A.modules(pkg))
    simple = {p: set(d) for p, d in graph.items()}
    assert A.cycles(simple) == [["campaign", "report"]]
    assert A.shortest_cycle(simple, ["campaign", "report"]) == ["campaign", "report", "campaign"]
    assert {(imp.line, imp.nested) for _, imp in graph["report"]["campaign"]} == {(2, True)}


def test_the_model_functions_import_no_lmfit():
    # lmfit style: plain numpy model functions; their lmfit models are washfit.laws.fitmodels.
    names = [i.name for i in A.imports(MODULES["washfit.model.models"])]
    assert not [n for n in names if n.split(".")[0] == "lmfit" or n.startswith("washfit.laws")]


def test_the_readers_and_the_simulator_do_not_know_each_other():
    # The simulator's truth is computed without the code it checks.
    for mine, other in (("io", "simulate"), ("simulate", "io")):
        assert other not in GRAPH.get(mine, {}), _where(GRAPH[mine][other])


def test_heavy_libraries_are_imported_nested_on_the_fast_path():
    # MNE's import-nesting rule: what `washfit analyze --tier fast` imports at module level pulls
    # in none of scipy.stats, scipy.optimize, lmfit, matplotlib, dask.
    closure = A.module_level_closure(A.FAST_PATH, MODULES)
    assert len(closure) > 20  # the closure really is followed through the packages
    bad = [
        f"{m}:{imp.line} imports {imp.name} (reached from {closure[m]})"
        for m, imp in A.heavy_at_module_level(MODULES)
        if m in closure
    ]
    assert bad == [], "move the import into the function that needs it:\n" + "\n".join(bad)


def test_the_nesting_check_sees_a_module_level_import(tmp_path):
    pkg = tmp_path / "washfit" / "demod"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "transfer.py").write_text("from washfit.demod import lockin\n")
    (pkg / "lockin.py").write_text(
        "import numpy\nfrom scipy.stats import norm\n\ndef f():\n    import lmfit\n"
    )
    mods = A.modules(tmp_path / "washfit")
    closure = A.module_level_closure(["washfit.demod.transfer"], mods)
    heavy = [(m, i.name) for m, i in A.heavy_at_module_level(mods) if m in closure]
    assert heavy == [("washfit.demod.lockin", "scipy.stats")]


def test_the_fast_path_imports_no_heavy_library_when_run():
    # The same rule, observed: import the fast path's modules in a fresh interpreter.
    code = (
        "import json, sys\n"
        f"for m in {list(A.FAST_PATH)!r}: __import__(m)\n"
        f"heavy = {list(A.HEAVY)!r}\n"
        "print(json.dumps(sorted(m for m in sys.modules if any(m == h or m.startswith(h + '.')"
        " for h in heavy))))\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_the_architecture_page_is_drawn_from_the_source():
    page = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert A.render(page) == page, (
        "run: python docs/_ext/architecture.py --write docs/architecture.md"
    )
