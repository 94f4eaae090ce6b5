"""The experiments reach into the package (stage-by-stage benchmarks call its inner programs):
every name they take from it exists, so that a rename inside the package cannot leave a
benchmark that fails only when someone runs it (bench_classify.py once did: pipeline._ASSOC)."""

import ast
import importlib
from pathlib import Path

import pytest

EXPERIMENTS = sorted((Path(__file__).resolve().parents[1] / "experiments").glob("*.py"))


def _package_names(tree: ast.AST):
    """(module, name, line) for every ``from dynslam_jax... import name`` and every attribute
    ``alias.name`` of a module imported from the package under ``alias``."""
    aliases = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "dynslam_jax":
            for a in node.names:
                full = f"{node.module}.{a.name}"
                try:
                    importlib.import_module(full)
                    aliases[a.asname or a.name] = full  # a module
                except ImportError:
                    yield node.module, a.name, node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "dynslam_jax" and a.asname:
                    aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
            yield aliases[node.value.id], node.attr, node.lineno


@pytest.mark.parametrize("path", EXPERIMENTS, ids=[p.name for p in EXPERIMENTS])
def test_every_package_name_an_experiment_uses_exists(path):
    missing = [f"{path.name}:{line}: {mod}.{name}" for mod, name, line in _package_names(ast.parse(path.read_text()))
               if not hasattr(importlib.import_module(mod), name)]
    assert not missing, missing


def test_the_check_sees_a_missing_name():
    tree = ast.parse("from dynslam_jax import pipeline as pl\nfrom dynslam_jax.poses import nothing_here\npl._ASSOC\npl.classify_log\n")
    found = {(m, n) for m, n, _ in _package_names(tree)}
    assert ("dynslam_jax.pipeline", "_ASSOC") in found and ("dynslam_jax.poses", "nothing_here") in found
    assert not [1 for m, n in found if not hasattr(importlib.import_module(m), n) and n == "classify_log"]
