"""The code generator's modules import each other without a cycle (every import counts, also the
ones inside functions): each module can be read, tested and replaced with only the ones below it."""

from __future__ import annotations

import ast
import graphlib
import shutil
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "codegen" / "smic_codegen"


def import_graph(package: Path) -> dict[str, set[str]]:
    """``{module: modules of the package it imports}`` from the sources (dotted names)."""
    modules = {}
    for path in package.rglob("*.py"):
        parts = path.relative_to(package.parent).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {m: set() for m in modules}
    for name, path in modules.items():
        here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                base = (".".join(here[:len(here) - node.level + 1]
                                 + ([node.module] if node.module else []))
                        if node.level else node.module)
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            graph[name] |= {t for t in targets if t in modules and t != name}
    return graph


def _cycle(graph):
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        return exc.args[1]
    return None


def test_no_import_cycle():
    graph = import_graph(PACKAGE)
    assert {"smic_codegen.spec", "smic_codegen.urdf", "smic_codegen.function_set"} <= set(graph)
    assert _cycle(graph) is None, _cycle(graph)


def test_a_cycle_is_found(tmp_path):
    """The check sees an import inside a function too (urdf importing spec back, the cycle the
    split removed)."""
    copy = tmp_path / "smic_codegen"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    urdf = copy / "urdf.py"
    urdf.write_text(urdf.read_text(encoding="utf-8")
                    + "\n\ndef _late():\n    from .spec import ModelSpec  # noqa: F401\n",
                    encoding="utf-8")
    cycle = _cycle(import_graph(copy))
    assert cycle is not None and "smic_codegen.urdf" in cycle and "smic_codegen.spec" in cycle


@pytest.mark.parametrize("module", ["errors", "expressions", "spec_parts", "spec_io", "validate",
                                    "spec", "urdf"])
def test_description_modules_do_not_import_casadi_at_import_time(module):
    """Reading a description needs no CasADi: no module-level ``import casadi`` in the modules
    the Python package imports (CasADi is imported inside the one evaluation function)."""
    tree = ast.parse((PACKAGE / f"{module}.py").read_text(encoding="utf-8"))
    top = [a.name for n in tree.body if isinstance(n, ast.Import) for a in n.names]
    top += [n.module for n in tree.body if isinstance(n, ast.ImportFrom) and n.module]
    assert not any(name.split(".")[0] == "casadi" for name in top), (module, top)
