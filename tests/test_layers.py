"""The architecture's dependency rule, checked on the import graph: layers only look down.

``ropearm/`` (the core: model, dynamics, codegen, sim, analyses, the job core) never imports
``ropearm.service`` or ``ropearm.web``; the viewer (``web/``) never imports the service; and
no front end rebuilds the job pipeline (they import ``ropearm.jobs``). Imports are read from
the source (every ``import`` and ``from ... import`` statement, relative ones resolved), so
an import inside a function counts too.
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


def imports_of(path: Path, module: str) -> set[str]:
    """Every module ``path`` (the module ``module``) imports, absolute names."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            out.add(prefix)
            out.update(f"{prefix}.{alias.name}" for alias in node.names)
    return out


def graph() -> dict[str, set[str]]:
    """module -> imported modules, for every module of the three source folders."""
    g: dict[str, set[str]] = {}
    for package, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            name = module_name(package, folder, path)
            g[name] = imports_of(path, name)
    return g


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
