"""The architecture's dependency rule, checked on the import graph: layers only look down.

``ropearm/`` (the core: model, dynamics, codegen, sim, analyses, the job core) never imports
``ropearm.service`` or ``ropearm.web``; the viewer (``web/``) never imports the service; and
no front end rebuilds the job pipeline (they import ``ropearm.jobs``). Imports are read from
the source (every ``import`` and ``from ... import`` statement, relative ones resolved), so
an import inside a function counts too.

Nor is there any import cycle among the project's modules (:func:`module_graph`,
:func:`import_cycles`): a cycle dodged with an import inside a function (or under
``TYPE_CHECKING``) is still one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: installed package name of each source folder
PACKAGES = {
    "ropearm": ROOT / "ropearm",
    "ropearm.service": ROOT / "service",
    "ropearm.web": ROOT / "web",
}


def module_name(package: str, folder: Path, path: Path) -> str:
    parts = list(path.relative_to(folder).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([package, *parts])


def import_statements(path: Path, module: str) -> list[tuple[str, tuple[str, ...]]]:
    """``(imported, names)`` of every import statement of ``path`` (the module ``module``),
    wherever it is (module level, inside a function, under ``TYPE_CHECKING``): ``import
    a.b`` is ``("a.b", ())``, ``from P import x, y`` is ``(P, ("x", "y"))`` with a relative
    ``P`` resolved to its absolute name."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    out: list[tuple[str, tuple[str, ...]]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, ()) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            out.append((prefix, tuple(alias.name for alias in node.names)))
    return out


def imports_of(path: Path, module: str) -> set[str]:
    """Every module ``path`` (the module ``module``) imports, absolute names."""
    out: set[str] = set()
    for prefix, names in import_statements(path, module):
        out.add(prefix)
        out.update(f"{prefix}.{name}" for name in names)
    return out


def graph() -> dict[str, set[str]]:
    """module -> imported modules, for every module of the three source folders."""
    g: dict[str, set[str]] = {}
    for package, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            name = module_name(package, folder, path)
            g[name] = imports_of(path, name)
    return g


def module_files(packages: dict[str, Path]) -> dict[str, Path]:
    """module name -> source file, for every module of the source folders ``packages``."""
    return {
        module_name(package, folder, path): path
        for package, folder in packages.items()
        for path in sorted(folder.rglob("*.py"))
    }


def module_graph(packages: dict[str, Path] = PACKAGES) -> dict[str, set[str]]:
    """module -> the modules OF THE PROJECT it imports: ``import a.b.c`` is an edge to
    ``a.b.c``; ``from P import name`` one to ``P.name`` when that is a module of the project,
    else to ``P`` (``name`` then being an attribute of ``P``). Imports of anything else
    (the standard library, third-party packages) and of the module itself are left out."""
    files = module_files(packages)
    g: dict[str, set[str]] = {}
    for module, path in files.items():
        edges: set[str] = set()
        for prefix, names in import_statements(path, module):
            for name in names or (None,):
                target = f"{prefix}.{name}" if name is not None else prefix
                if target not in files:
                    target = prefix
                if target in files and target != module:
                    edges.add(target)
        g[module] = edges
    return g


def strongly_connected(g: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of ``g`` with more than one module, each
    sorted, in sorted order (iterative: no recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for root in sorted(g):
        if root in index:
            continue
        work = [(root, iter(sorted(g[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, successors = work[-1]
            for w in successors:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(g.get(w, ())))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    if len(component) > 1:
                        out.append(sorted(component))
    return sorted(out)


def _path(g: dict[str, set[str]], members: set[str], start: str, goal: str) -> list[str]:
    """A shortest path ``start -> ... -> goal`` inside ``members`` (breadth first)."""
    before: dict[str, str | None] = {start: None}
    queue = [start]
    for v in queue:
        if v == goal:
            break
        for w in sorted(g[v] & members):
            if w not in before:
                before[w] = v
                queue.append(w)
    path: list[str] = []
    node: str | None = goal
    while node is not None:
        path.append(node)
        node = before[node]
    return path[::-1]


def import_cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``g``, each as a chain ``[a, b, ..., a]``: for every import
    inside a strongly connected component, the shortest cycle through it (so every import
    that takes part in a cycle shows in one), each cycle once, starting at its first
    module in sorted order; the cycles sorted."""
    out: list[list[str]] = []
    for component in strongly_connected(g):
        members = set(component)
        for a in component:
            for b in sorted(g[a] & members):
                ring = [a, *_path(g, members, b, a)[:-1]]
                k = ring.index(min(ring))
                chain = ring[k:] + ring[:k] + [ring[k]]
                if chain not in out:
                    out.append(chain)
    return sorted(out)


def cycle_report(cycles: list[list[str]]) -> str:
    """One readable line per cycle: ``a -> b -> c -> a``."""
    return "\n".join(" -> ".join(chain) for chain in cycles)


def layer(module: str) -> str:
    for package in ("ropearm.service", "ropearm.web"):
        if module == package or module.startswith(package + "."):
            return package
    return "ropearm"


def violations(g: dict[str, set[str]], forbidden: dict[str, tuple[str, ...]]) -> list[str]:
    out = []
    for module, imported in sorted(g.items()):
        for target in sorted(imported):
            for banned in forbidden.get(layer(module), ()):
                if target == banned or target.startswith(banned + "."):
                    out.append(f"{module} imports {target}")
    return out


FORBIDDEN = {
    "ropearm": ("ropearm.service", "ropearm.web"),
    "ropearm.web": ("ropearm.service",),
}


def test_the_core_never_imports_its_front_ends():
    g = graph()
    assert len(g) > 60  # the walk saw the packages
    assert violations(g, FORBIDDEN) == []


def test_the_rule_catches_a_violation(tmp_path):
    """The check itself: a core module importing the service (relative or absolute, at
    module level or inside a function) is reported."""
    for source in (
        "from ..service import app\n",
        "def f():\n    import ropearm.service.store\n",
        "from ropearm.web.sources import FileSource\n",
    ):
        path = tmp_path / "mod.py"
        path.write_text(source)
        g = {"ropearm.sweep.mod": imports_of(path, "ropearm.sweep.mod")}
        assert violations(g, FORBIDDEN), source


@pytest.mark.parametrize(
    "front_end",
    [
        "ropearm.cli.main",
        "ropearm.service.runner",
        "ropearm.service.api.context",
        "ropearm.sweep.tasks",
    ],
)
def test_front_ends_run_jobs_through_the_job_core(front_end):
    """The front ends import the job core, and none imports the pieces the pipeline owns
    (the default states and inputs, the step rule) to rebuild it."""
    imported = graph()[front_end]
    assert any(m == "ropearm.jobs" or m.startswith("ropearm.jobs.") for m in imported)
    rebuilt = {"ropearm.sim.state.example2_inputs", "ropearm.sim.state.EXAMPLE1_STATE"}
    assert not imported & rebuilt


def test_no_import_cycles():
    """No module of the project imports, directly or through others, a module that imports
    it back; an import inside a function counts (a cycle dodged that way is still one)."""
    g = module_graph()
    assert len(g) > 60  # the walk saw the packages
    assert "ropearm.sim.signals" in g["ropearm"]  # and the edges
    cycles = import_cycles(g)
    assert not cycles, f"{len(cycles)} import cycle(s):\n{cycle_report(cycles)}"


def test_the_cycle_check_reports_a_planted_cycle(tmp_path):
    """The check itself: two fake modules importing each other (one inside a function,
    absolute, naming the other as a name of the package) are reported as one cycle; the
    package ``__init__`` importing one of them (``from P import name`` is an edge to the
    module ``P.name``, not to ``P``) and an acyclic neighbour add none."""
    pkg = tmp_path / "fake"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .a import f\n")
    (pkg / "a.py").write_text("import os\n\nfrom .b import g\n\n\ndef f():\n    return g()\n")
    (pkg / "b.py").write_text(
        "import fake.c\n\n\ndef g():\n    from fake import a\n\n    return a, fake.c\n"
    )
    (pkg / "c.py").write_text("from . import VALUE\n")  # an attribute of the package
    g = module_graph({"fake": pkg})
    assert g == {
        "fake": {"fake.a"},
        "fake.a": {"fake.b"},
        "fake.b": {"fake.a", "fake.c"},
        "fake.c": {"fake"},
    }
    # fake.c -> fake -> fake.a -> fake.b -> fake.c: a second cycle, through the package
    assert cycle_report(import_cycles(g)).splitlines() == [
        "fake -> fake.a -> fake.b -> fake.c -> fake",
        "fake.a -> fake.b -> fake.a",
    ]
    (pkg / "c.py").write_text("VALUE = 1\n")
    assert cycle_report(import_cycles(module_graph({"fake": pkg}))) == (
        "fake.a -> fake.b -> fake.a"
    )
