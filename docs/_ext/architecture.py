"""washfit's package graph, read from its source: the one source of docs/architecture.md's tables.

Every ``import`` and ``from ... import`` in washfit/ is parsed with :mod:`ast` (module level and
inside functions); nothing is imported. ``tests/test_architecture.py`` checks the graph with the
same functions, and ``python docs/_ext/architecture.py --write docs/architecture.md`` rewrites the
generated block of the page (the test fails when the page differs from what this writes).
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "washfit"

#: Libraries too heavy for the fast path to import at module level (the fast tier loads none).
HEAVY = ("scipy.stats", "scipy.optimize", "lmfit", "matplotlib", "dask", "distributed")

#: What ``washfit analyze --tier fast --no-report`` imports to analyse a campaign: the fast path.
FAST_PATH = (
    "washfit.cli",
    "washfit.cli.analyze_cmd",
    "washfit.campaign.runner",
    "washfit.io",
    "washfit.demod.transfer",
    "washfit.laws.fit",
    "washfit.model.stability",
    "washfit.free.freeruns",
    "washfit.records.results_xarray",
)

BEGIN = "<!-- stages: begin (python docs/_ext/architecture.py --write docs/architecture.md) -->"
END = "<!-- stages: end -->"


@dataclass(frozen=True)
class Import:
    """One import statement's target, as written in a module."""

    name: str  #: dotted module (``from washfit import x`` gives ``washfit.x``)
    line: int
    nested: bool  #: inside a function (runs when called, not on import)


def stages():
    """The stage packages and their roles, lowest first (``washfit.STAGES``).

    Returns
    -------
    tuple of (str, str)
    """
    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "STAGES" for t in node.targets
        ):
            return tuple(tuple(pair) for pair in ast.literal_eval(node.value))
    raise LookupError("washfit/__init__.py defines no STAGES")


def modules(root=PACKAGE):
    """Every module of the package: {dotted name: path}.

    Parameters
    ----------
    root : pathlib.Path
        The package folder. [-]

    Returns
    -------
    dict of str to pathlib.Path
    """
    out = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("")
        out[".".join(rel.parts).removesuffix(".__init__")] = path
    return out


def _targets(node, module, is_package):
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if not isinstance(node, ast.ImportFrom):
        return []
    base = node.module or ""
    if node.level:  # relative: resolve against the importing module's package
        parts = module.split(".")[: None if is_package else -1]
        parts = parts[: len(parts) - node.level + 1]
        base = ".".join(parts + ([base] if base else []))
    if base == "washfit":
        return [f"washfit.{a.name}" for a in node.names]
    # `from a.b import c` may import the module a.b.c: both are targets.
    return [base] + [f"{base}.{a.name}" for a in node.names if a.name != "*"]


def imports(path, module="", is_package=False):
    """Every import of one file, with whether it sits inside a function.

    Parameters
    ----------
    path : pathlib.Path
        The source file. [-]
    module : str, optional
        Its dotted name, to resolve relative imports. [-]
    is_package : bool, optional
        Whether it is a package's ``__init__.py``. [-]

    Returns
    -------
    list of Import
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []

    def visit(node, nested):
        for child in ast.iter_child_nodes(node):
            inner = nested or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            for name in _targets(child, module, is_package):
                out.append(Import(name, child.lineno, nested))
            visit(child, inner)

    visit(tree, False)
    return out


def package_of(name):
    """The stage package of a washfit module (``washfit.laws.fit`` -> ``laws``), else None.

    Parameters
    ----------
    name : str
        Dotted module name. [-]

    Returns
    -------
    str or None
        None for the top-level package itself (``washfit``, ``washfit.__version__``,
        ``washfit.__main__``), which is the entry point, not a stage.
    """
    parts = name.split(".")
    if parts[0] != "washfit" or len(parts) < 2 or parts[1].startswith("__"):
        return None
    return parts[1]


def package_graph(mods=None):
    """Package-level imports: {package: {imported package: [(module, Import), ...]}}.

    Parameters
    ----------
    mods : dict, optional
        {dotted name: path}, default :func:`modules`. [-]

    Returns
    -------
    dict
    """
    mods = modules() if mods is None else mods
    graph = {}
    for module, path in mods.items():
        mine = package_of(module)
        if mine is None:
            continue
        edges = graph.setdefault(mine, {})
        for imp in imports(path, module, path.name == "__init__.py"):
            theirs = package_of(imp.name)
            if theirs is not None and theirs != mine:
                edges.setdefault(theirs, []).append((module, imp))
    return graph


def cycles(graph):
    """The import circles between packages: strongly connected components of two or more.

    Parameters
    ----------
    graph : dict
        {package: iterable of imported packages}. [-]

    Returns
    -------
    list of list of str
        Each circle's packages, sorted; empty when the graph is acyclic.
    """
    index, low, stack, on, out = {}, {}, [], set(), []

    def strong(v):  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def shortest_cycle(graph, component):
    """The shortest circle of imports through the packages of one strongly connected component.

    Parameters
    ----------
    graph : dict
        {package: iterable of imported packages}. [-]
    component : list of str
        One of :func:`cycles`' components. [-]

    Returns
    -------
    list of str
        The packages in import order, the first repeated at the end (``[a, b, a]``).
    """
    inside, best = set(component), []
    for start in sorted(component):
        prev, level, found = {start: None}, [start], None
        while level and found is None:  # breadth first: the first way back is the shortest
            nxt = []
            for v in level:
                for w in sorted(graph.get(v, ())):
                    if w == start and found is None:
                        found = v
                    elif w in inside and w not in prev:
                        prev[w] = v
                        nxt.append(w)
            level = nxt
        if found is None:
            continue
        path = [found]
        while prev[path[-1]] is not None:
            path.append(prev[path[-1]])
        cyc = [*reversed(path), start]
        if not best or len(cyc) < len(best):
            best = cyc
    return best


def module_level_closure(entries, mods=None):
    """The washfit modules that importing `entries` runs: module-level imports, transitively.

    Parameters
    ----------
    entries : iterable of str
        Dotted module names. [-]
    mods : dict, optional
        {dotted name: path}, default :func:`modules`. [-]

    Returns
    -------
    dict of str to str
        {module: the module that first imported it}.
    """
    mods = modules() if mods is None else mods
    seen = {e: e for e in entries if e in mods}
    todo = list(seen)
    while todo:
        module = todo.pop()
        path = mods[module]
        parents = [".".join(module.split(".")[:n]) for n in range(2, module.count(".") + 1)]
        names = parents + [
            i.name for i in imports(path, module, path.name == "__init__.py") if not i.nested
        ]
        for name in names:
            if name in mods and name not in seen:
                seen[name] = module
                todo.append(name)
    return seen


def heavy_at_module_level(mods=None, heavy=HEAVY):
    """Module-level imports of heavy libraries: [(module, Import)].

    Parameters
    ----------
    mods : dict, optional
        {dotted name: path}, default :func:`modules`. [-]
    heavy : tuple of str
        Library prefixes. [-]

    Returns
    -------
    list of (str, Import)
    """
    mods = modules() if mods is None else mods
    out = {}
    for module, path in mods.items():
        for imp in imports(path, module, path.name == "__init__.py"):
            if not imp.nested and any(imp.name == h or imp.name.startswith(h + ".") for h in heavy):
                out.setdefault((module, imp.line), imp)  # one statement, once
    return [(module, imp) for (module, _), imp in out.items()]


def stage_table(graph=None):
    """The stages as a Markdown table: package, job, modules, what it imports.

    Parameters
    ----------
    graph : dict, optional
        Default :func:`package_graph`. [-]

    Returns
    -------
    str
    """
    graph = package_graph() if graph is None else graph
    mods = modules()
    rows = [
        "| # | package | its job | modules | imports from |",
        "|---|---|---|---|---|",
    ]
    for i, (name, job) in enumerate(stages(), 1):
        own = sorted(
            m.split(".", 2)[2] if m.count(".") >= 2 else "`__init__`"
            for m in mods
            if package_of(m) == name and m != f"washfit.{name}"
        )
        own = ", ".join(f"`{m}`" if not m.startswith("`") else m for m in own) or "–"
        deps = ", ".join(f"`{d}`" for d in sorted(graph.get(name, {}))) or "–"
        rows.append(f"| {i} | `washfit.{name}` | {job} | {own} | {deps} |")
    return "\n".join(rows)


def render(page):
    """`page` with its generated block replaced by the current table.

    Parameters
    ----------
    page : str
        The page's text, with the :data:`BEGIN` and :data:`END` markers. [-]

    Returns
    -------
    str

    Raises
    ------
    ValueError
        When a marker is missing.
    """
    if BEGIN not in page or END not in page:
        raise ValueError(f"the page has no {BEGIN!r} ... {END!r} block")
    head, rest = page.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{stage_table()}\n{END}{tail}"


def main(argv=None):
    """``python docs/_ext/architecture.py [--write PAGE]``: print or write the stage table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=Path, help="rewrite the generated block of this page")
    args = parser.parse_args(argv)
    if args.write is None:
        print(stage_table())
        return 0
    args.write.write_text(render(args.write.read_text(encoding="utf-8")), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
