"""The package's rooms import on their own and lean on each other one way: every submodule
imports in a fresh interpreter, and the graph of the package's imports has no cycle."""

from __future__ import annotations

import ast
import importlib.util
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import uam_gym

ROOT = Path(uam_gym.__file__).parent
#: Submodules that need an optional extra to import.
EXTRAS = {"uam_gym.envs.sb3": "stable_baselines3", "uam_gym.sb3": "stable_baselines3",
          "uam_gym.training.train": "stable_baselines3"}


def _modules() -> list[str]:
    names = ["uam_gym"]
    for info in pkgutil.walk_packages([str(ROOT)], prefix="uam_gym."):
        names.append(info.name)
    return sorted(names)


def _path(module: str) -> Path:
    rel = Path(*module.split(".")[1:])
    pkg = ROOT / rel / "__init__.py"
    return pkg if pkg.is_file() else (ROOT / rel).with_suffix(".py")


def _is_guard(test: ast.expr, name: str) -> bool:
    """``if TYPE_CHECKING:`` / ``if __name__ == "__main__":``."""
    if name == "TYPE_CHECKING":
        return (isinstance(test, ast.Name) and test.id == name) or (
            isinstance(test, ast.Attribute) and test.attr == name)
    return (isinstance(test, ast.Compare) and isinstance(test.left, ast.Name)
            and test.left.id == "__name__")


def _imports(module: str, known: set[str]) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its body, lazy imports in
    functions included. Left out: imports under ``if TYPE_CHECKING:`` (never run) and under
    ``if __name__ == "__main__":`` (run as ``__main__``, another module object)."""
    tree = ast.parse(_path(module).read_text())
    is_pkg = _path(module).name == "__init__.py"
    out: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and (_is_guard(node.test, "TYPE_CHECKING")
                                         or _is_guard(node.test, "__main__")):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".")[: len(module.split(".")) - node.level + is_pkg]
                base = ".".join([*parts, *([base] if base else [])])
            # `from P import m` imports the module P.m if there is one, else a name of P.
            out.update(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                       for a in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    # A package importing its own submodules (re-exports) runs them as it is imported: an
    # edge like any other. A module's own parent packages are imported before it, whatever
    # it imports: not edges.
    parts = module.split(".")
    parents = {".".join(parts[:k]) for k in range(1, len(parts))}
    return {m for m in out if m in known and m != module and m not in parents}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (found := dfs(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := dfs(node)):
            return found
    return None


def test_the_package_imports_form_no_cycle():
    known = {m for m in _modules() if _path(m).is_file()}  # not the extension _core
    graph = {m: _imports(m, known) for m in known}
    assert graph["uam_gym.evaluation.episodes"], "the AST walk found no edge: broken check"
    cycle = _cycle(graph)
    assert cycle is None, " -> ".join(cycle or [])


def test_the_cycle_check_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


@pytest.mark.parametrize("module", _modules())
def test_every_module_imports_alone(module):
    extra = EXTRAS.get(module)
    if extra is not None and importlib.util.find_spec(extra) is None:
        pytest.skip(f"{module} needs {extra}")
    proc = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
