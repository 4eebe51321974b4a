"""The layers of docs/architecture.md hold: every module imports only its own layer and those
below it, the library never imports its applications, and a mechanism can be described,
validated and printed without loading the compiled core or evaluating anything."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "projctl"

# The layers, bottom up (docs/architecture.md). A module may import its own layer and lower ones.
LAYERS = ["errors", "_core", "core", "_kernels", "model", "mechanisms", "control", "simulation", "identification",
          "testing", "apps"]
LIBRARY = set(LAYERS[: LAYERS.index("identification") + 1])


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "projctl":
        return None
    return parts[1] if len(parts) > 1 else "__init__"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, int]]:
    """(absolute module, line) of every projctl import in a file, relative ones resolved."""
    tree = ast.parse(path.read_text())
    here = _module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] if node.module else [f"{mod}.{a.name}" for a in node.names]
            else:
                names = [node.module or ""]
            out += [(n, node.lineno) for n in names if n.startswith("projctl")]
        elif isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.startswith("projctl")]
    return out


FILES = sorted(p for p in PACKAGE.rglob("*.py") if p.relative_to(PACKAGE).parts[0] != "__init__.py")
_ALL_MODULES = {_module_name(p) for p in PACKAGE.rglob("*.py")}


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(PACKAGE)) for p in FILES])
def test_modules_import_only_downwards(path):
    own = _layer(_module_name(path))
    assert own in LAYERS, f"{path} lies in no layer of docs/architecture.md"
    for module, line in _imports(path):
        target = _layer(module)
        if target == "__init__":  # the package root only re-exports: no module needs it
            pytest.fail(f"{path.name}:{line} imports the package root; import the defining module")
        assert target in LAYERS, f"{path.name}:{line}: {module} lies in no layer"
        assert LAYERS.index(target) <= LAYERS.index(own), (
            f"{path.relative_to(PACKAGE)}:{line} ({own}) imports {module} ({target}), a higher layer")
        if own in LIBRARY:
            assert target in LIBRARY, f"the library module {path.name} imports the application {module}"


def test_every_module_is_in_the_architecture_page():
    page = (PACKAGE.parents[1] / "docs" / "architecture.md").read_text()
    for path in FILES:
        rel = str(path.relative_to(PACKAGE))
        if path.name == "__init__.py":
            continue
        assert f"`{rel}`" in page, f"docs/architecture.md does not describe {rel}"


def test_a_mechanism_is_described_without_the_compiled_core_or_evaluation():
    code = """
import sys
import numpy as np
from projctl.model import Closure, FrameTask
from projctl.mechanisms.planar import Link, PlanarBuilder
b = PlanarBuilder()
b.chain([Link(0.2, 0.3), Link(0.25, 0.3)], ["m1", "p1"], base=(-0.1, 0.0))
b.chain([Link(0.2, 0.3), Link(0.25, 0.3)], ["m2", "p2"], base=(0.1, 0.0))
mech = b.build(["m1", "m2"], [Closure("p1_tip", "p2_tip", translation=(0, 1))],
               {"tip": FrameTask("p1_tip", translation=(0, 1))})
print(repr(mech), mech.plan.sizes("tip"))
assert mech._evaluator is None, "construction evaluated"
assert "projctl._core" not in sys.modules, "the compiled core was loaded"
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Mechanism('mechanism', N=4, n=2, m=2, r=2" in done.stdout


def test_import_projctl_loads_nothing_compiled():
    code = "import sys, projctl; projctl.Projection; assert 'projctl._core' not in sys.modules; print('ok')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr


def _top_level_imports(path: Path) -> set[str]:
    """The projctl modules a file imports when it is imported (module level, outside
    ``if TYPE_CHECKING``), relative ones resolved."""
    tree = ast.parse(path.read_text())
    here = _module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    out = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module or ""
            subs = {f"{mod}.{a.name}" for a in node.names}
            known = {s for s in subs if s in _ALL_MODULES}
            # "from . import status" imports the submodule, not (for the cycle) the package
            out.update(known if known else {mod})
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.startswith("projctl")}


def test_no_import_cycles():
    modules = {_module_name(p): p for p in FILES}
    graph = {name: {m for m in _top_level_imports(path) if m in modules and m != name}
             for name, path in modules.items()}
    done: set[str] = set()

    def visit(node: str, stack: list[str]) -> None:
        if node in stack:
            pytest.fail("import cycle: " + " -> ".join(stack[stack.index(node):] + [node]))
        if node in done:
            return
        for nxt in graph[node]:
            visit(nxt, stack + [node])
        done.add(node)

    for name in graph:
        visit(name, [])
