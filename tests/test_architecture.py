"""The import rules of docs/architecture.md, checked by parsing every module's imports.

Every ``import`` and ``from ... import`` in washfit/ (module level and inside functions) is read
with :mod:`ast`; no module is imported, so a rule broken by a lazy import is caught too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "washfit"

#: Layers, lowest first: a module may import washfit modules of its own layer or lower ones.
#: A new module must be placed here (docs/architecture.md says where).
LAYERS = {
    "base": {
        "washfit",
        "washfit.__init__",
        "errors",
        "glossary",
        "checks",
        "atomic",
        "schema",
        "qc",
        "distributions",
        "brent",
        "clock",
        "tiers",
        "results",
        "datadict",
        "results_xarray",
        "lazy_dask",
    },
    "input": {"io", "simulate", "profiles.naming", "profiles.reader", "profiles.units"},
    "analysis": {
        "lockin",
        "models",
        "fitmodels",
        "transfer",
        "freeplow",
        "stability",
        "laws",
        "fisher",
        "growth",
        "ladder",
        "freeruns",
        "meta",
        "randeff",
        "profiles",
    },
    "output": {
        "report",
        "design",
        "design_campaign",
        "design_config",
        "profiles.figures",
        "profiles.report",
    },
    "pipeline": {"campaign", "profiles.workflow"},
    "tools": {"bench", "cli", "__main__"},
}
ORDER = list(LAYERS)


def _top(module):
    """washfit.io.tdms -> io.tdms; washfit -> washfit (the layer is looked up by prefix)."""
    parts = module.split(".")
    return ".".join(parts[1:]) if len(parts) > 1 else "washfit"


def _layer(top):
    # The longest listed prefix decides: washfit.profiles spans layers (its readers are input, its
    # report is output), so some entries name a submodule ("profiles.report").
    parts = top.split(".")
    for n in range(len(parts), 0, -1):
        for name, members in LAYERS.items():
            if ".".join(parts[:n]) in members:
                return name
    return None


def _modules():
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        yield ".".join(rel.parts).removesuffix(".__init__"), path


def _imports(path):
    """(imported module, line) for every import in the file; `from washfit import x` gives washfit.x."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "washfit":
                out += [(f"washfit.{a.name}", node.lineno) for a in node.names]
            else:
                out.append((node.module, node.lineno))
    return out


MODULES = list(_modules())


def test_every_module_has_a_layer():
    missing = sorted({_top(m) for m, _ in MODULES if _layer(_top(m)) is None})
    assert not missing, f"place {missing} in LAYERS here and in docs/architecture.md"


@pytest.mark.parametrize("module, path", MODULES, ids=[m for m, _ in MODULES])
def test_no_module_imports_a_higher_layer(module, path):
    mine = _layer(_top(module))
    if mine is None:
        pytest.fail(f"{module} has no layer: place it in LAYERS and docs/architecture.md")
    bad = []
    for name, line in _imports(path):
        if not name.startswith("washfit"):
            continue
        theirs = _layer(_top(name))
        if theirs is not None and ORDER.index(theirs) > ORDER.index(mine):
            bad.append(f"{path.name}:{line}: {module} ({mine}) imports {name} ({theirs})")
    assert not bad, "\n".join(bad)


def _offending(prefix, banned):
    bad = []
    for module, path in MODULES:
        if module != prefix and not module.startswith(prefix + "."):
            continue
        for name, line in _imports(path):
            if any(name == b or name.startswith(b + ".") for b in banned):
                bad.append(f"{path.relative_to(ROOT.parent)}:{line}: imports {name}")
    return bad


def test_the_model_functions_import_no_lmfit_and_no_other_stage():
    # lmfit style: plain numpy model functions; the lmfit models are washfit.fitmodels.
    assert _offending("washfit.models", ["lmfit", "washfit.laws", "washfit.fitmodels"]) == []


def test_the_readers_and_the_simulator_do_not_know_each_other_nor_the_analysis():
    # The simulator's truth is computed independently of the code it checks. A submodule listed in
    # a lower layer (profiles.naming, an input) is not the analysis.
    for prefix, other in (("washfit.io", "simulate"), ("washfit.simulate", "io")):
        bad = [
            f"{path.name}:{line}: {module} imports {name}"
            for module, path in MODULES
            if module == prefix or module.startswith(prefix + ".")
            for name, line in _imports(path)
            if name.startswith("washfit.")
            and (_top(name).split(".")[0] == other or _layer(_top(name)) == "analysis")
        ]
        assert bad == []


def test_the_rule_checker_sees_a_violation(tmp_path):
    # The parser itself: a lazy upward import inside a function is found.
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from washfit.report import build_report\n    import lmfit\n")
    assert _imports(f) == [("washfit.report", 2), ("lmfit", 3)]
