"""pyproject.toml lists every subpackage (it cannot use discovery: see the comment there)."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "washfit").rglob("__init__.py")
    }
    assert found <= listed, (
        f"add to pyproject.toml [tool.setuptools] packages: {sorted(found - listed)}"
    )
    assert (
        "washfit.data_schema" in listed
        and (ROOT / "data_schema" / "run_properties.schema.json").is_file()
    )
