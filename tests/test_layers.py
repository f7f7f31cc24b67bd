"""The layers of docs/architecture (and ``docs/environments.md``), enforced by reading every module.

=============  ===============================================  ==============================
layer          modules                                          may import / name
=============  ===============================================  ==============================
app            ``rdr_advice/cli.py``, ``rdr_advice/__main__.py``  everything; env ids
               ``rdr_advice/commands/``
definitions    the paper's experiment definitions               the core; env ids
               ``rdr_advice/experiments/spec.py`` (read by
               the runner by experiment name)
integrations   ``rdr_advice/integrations/``                     the core, torch and the
                                                                learning libraries (extras);
                                                                no ``agents``/``envs``, no ids
core           every other module of ``rdr_advice`` (the web    the core only: no ``agents``,
               view included: it is a front end of the          ``envs``, ``torch``,
               session and knows no world)                      ``pymunk``; no env ids
learners       ``agents/``                                      the core, ``envs``; no env ids
worlds         ``envs/``                                        the core; their own ids
=============  ===============================================  ==============================

An import counts however it is written: ``import x``, ``from x import y``, inside a function
(lazily), ``importlib.import_module("x")`` / ``__import__("x")``, or a string naming a module
(``"agents.experiments:run_unit"``). An env id is any id in gymnasium's registry once the
profiles are loaded (ours and gymnasium's own), found in a string that is not documentation
(docstrings and other bare string statements are documentation).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

APP = ("rdr_advice/cli.py", "rdr_advice/__main__.py", "rdr_advice/commands/")
#: the paper's experiment definitions: they name env ids, and the runner reads them by name
DEFINITIONS = ("rdr_advice/experiments/spec.py",)
INTEGRATIONS = ("rdr_advice/integrations/",)

#: top-level packages each layer must not reach
FORBIDDEN = {
    "core": ("agents", "envs", "torch", "pymunk", "stable_baselines3"),
    "definitions": ("agents", "envs", "torch", "pymunk", "stable_baselines3"),
    "integrations": ("agents", "envs"),
    "learners": (),
    "worlds": ("agents",),
}
#: app-layer modules of rdr_advice that no lower layer may import
APP_MODULES = ("rdr_advice.cli", "rdr_advice.commands", "rdr_advice.__main__")


def layer_of(rel: str) -> str:
    if rel.startswith("agents/"):
        return "learners"
    if rel.startswith("envs/"):
        return "worlds"
    if any(rel == p or (p.endswith("/") and rel.startswith(p)) for p in APP):
        return "app"
    if rel in DEFINITIONS:
        return "definitions"
    if any(rel.startswith(p) for p in INTEGRATIONS):
        return "integrations"
    return "core"


def modules() -> list[str]:
    out = []
    for package in ("rdr_advice", "agents", "envs"):
        out += [p.relative_to(ROOT).as_posix() for p in sorted((ROOT / package).rglob("*.py"))]
    return out


def _documentation(tree: ast.AST) -> set[int]:
    """ids of the string constants that are documentation (bare string statements)."""
    return {id(node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)}


def _strings(tree: ast.AST):
    docs = _documentation(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            yield node


def _absolute(rel: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = rel[:-3].split("/")[:-1] if not rel.endswith("__init__.py") else rel.split("/")[:-1]
    base = package[:len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports(rel: str, tree: ast.AST):
    """``(line, module)`` of every import of the module, however written."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(rel, node)
            yield node.lineno, module
            for alias in node.names:  # from rdr_advice import commands
                yield node.lineno, f"{module}.{alias.name}"
    for node in _strings(tree):  # import_module("x"), __import__("x"), "x.y:attr"
        match = re.fullmatch(r"([A-Za-z_][\w]*(?:\.[A-Za-z_]\w*)*)(?::[\w.]+)?", node.value)
        if match and ("." in node.value or ":" in node.value):
            yield node.lineno, match.group(1)
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in ("import_module", "__import__", "find_spec"):
                yield node.lineno, node.args[0].value


def _reaches(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


@pytest.fixture(scope="module")
def env_ids() -> tuple[str, ...]:
    import gymnasium

    from rdr_advice.profiles import iter_profiles

    ours = tuple(profile.env_id for profile in iter_profiles())  # registers the project's ids
    return tuple(sorted(set(ours) | set(gymnasium.registry), key=len, reverse=True))


def _parse(rel: str) -> ast.AST:
    return ast.parse((ROOT / rel).read_text(encoding="utf-8"), filename=rel)


@pytest.mark.parametrize("rel", [m for m in modules() if layer_of(m) != "app"])
def test_no_module_below_the_app_layer_imports_what_its_layer_may_not(rel):
    tree = _parse(rel)
    layer = layer_of(rel)
    bad = sorted({f"{rel}:{line}: {module}" for line, module in imports(rel, tree)
                  if any(_reaches(module, p) for p in FORBIDDEN[layer] + APP_MODULES)})
    assert not bad, f"the {layer} layer may not import these:\n" + "\n".join(bad)


@pytest.mark.parametrize("rel", [m for m in modules()
                                 if layer_of(m) not in ("app", "definitions", "worlds")])
def test_no_module_outside_the_app_layer_and_the_worlds_names_an_environment_id(rel, env_ids):
    tree = _parse(rel)
    pattern = re.compile(r"(?<![\w/.-])(" + "|".join(map(re.escape, env_ids)) + r")(?![\w-])")
    bad = [f"{rel}:{node.lineno}: {match.group(1)!r}" for node in _strings(tree)
           for match in [pattern.search(node.value)] if match]
    assert not bad, ("environment ids belong to the app layer and the worlds' profiles "
                     "(rdr_advice.profiles):\n" + "\n".join(bad))


def test_the_layer_check_sees_lazy_imports_string_imports_and_ids():
    source = '''
"""A docstring may say rdr_advice/MountainCar-v0 and envs.mountain_car."""
import importlib
def f():
    import torch
    from envs import mountain_car
    importlib.import_module("agents.dqn")
    RUNNER = "agents.experiments:run_unit"
    return "rdr_advice/MountainCar-v0"
'''
    tree = ast.parse(source)
    found = {module for _, module in imports("rdr_advice/x.py", tree)}
    assert {"torch", "envs", "agents.dqn", "agents.experiments"} <= found
    strings = [node.value for node in _strings(tree)]
    assert "rdr_advice/MountainCar-v0" in strings
    assert not any("docstring" in s for s in strings)


def test_relative_imports_are_resolved_to_their_package():
    tree = ast.parse("from ..commands import train\nfrom . import spec\n")
    found = {module for _, module in imports("rdr_advice/experiments/runner.py", tree)}
    assert "rdr_advice.commands" in found and "rdr_advice.experiments.spec" in found
