"""The package's layering, one way: foundation -> config -> engine (gpu, worley, scene, renderer)
-> the Python API -> the jobs and other clients -> the CLI (docs/ARCHITECTURE.md). Read from the
source's imports (every import, at any depth), so a new import that points up fails here."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "vkclouds"

# the rank of each module (a prefix names a subpackage); a module imports only its own rank or below
RANKS = {
    "vkclouds._version": 0,
    "vkclouds.errors": 0,
    "vkclouds.extras": 0,
    "vkclouds.schema": 1,
    "vkclouds.colour": 1,
    "vkclouds.display": 1,
    "vkclouds.progress": 1,
    "vkclouds.hostmem": 1,
    "vkclouds.writers": 1,
    "vkclouds.spirv_reflect": 1,
    "vkclouds.config": 2,
    "vkclouds.presets": 2,
    "vkclouds.worley.params": 2,
    "vkclouds.worley.reference": 2,
    "vkclouds.exports": 2,
    "vkclouds.meshfiles": 2,
    "vkclouds.weather": 2,
    "vkclouds.gpu": 3,
    "vkclouds.worley": 3,
    "vkclouds.scene": 3,
    "vkclouds.renderer": 3,
    "vkclouds.api": 4,
    "vkclouds": 5,  # the package root re-exports the API: nothing below the clients imports it
    "vkclouds.jobs": 6,
    "vkclouds.viewer": 6,
    "vkclouds.inspector": 6,
    "vkclouds.bench": 6,
    "vkclouds.bake": 6,
    "vkclouds.shadercheck": 6,
    "vkclouds.cli": 7,
    "vkclouds.__main__": 7,
}
# third-party modules a function may import on first use: optional extras and heavy codecs
LAZY = {"glfw", "imageio", "imageio_ffmpeg", "sarif_om", "jschema_to_python", "OpenEXR", "Imath", "trimesh"}


def _name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _rank(module: str) -> int:
    best = None
    for prefix in RANKS:
        if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > len(best)):
            best = prefix
    assert best is not None, f"{module} has no rank in tests/test_layers.py: place it in a layer"
    return RANKS[best]


def _modules():
    return sorted(PACKAGE.rglob("*.py"))


def _imports(path: Path):
    """(imported vkclouds module, line, at module level) for every import of ``path``."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "vkclouds":  # from vkclouds import jobs: the submodule, else the root
                targets = [
                    f"vkclouds.{a.name}" if (PACKAGE / a.name).exists() or (PACKAGE / f"{a.name}.py").exists() else "vkclouds" for a in node.names
                ]
            else:
                targets = [node.module]
        else:
            continue
        for t in targets:
            yield t, node.lineno, node.col_offset == 0


@pytest.mark.parametrize("path", _modules(), ids=lambda p: _name(p))
def test_imports_point_down(path):
    me = _name(path)
    mine = _rank(me)
    for target, line, _ in _imports(path):
        if target == "vkclouds" or target.startswith("vkclouds."):
            assert _rank(target) <= mine, f"{me} (layer {mine}) imports {target} (layer {_rank(target)}) at line {line}"


@pytest.mark.parametrize("path", sorted((PACKAGE / "gpu").glob("*.py")), ids=lambda p: _name(p))
def test_gpu_imports_no_client(path):
    """gpu/ is a service layer: it knows Vulkan, not the renderer, the noise or the commands."""
    for target, line, _ in _imports(path):
        if target.startswith("vkclouds"):
            assert target.startswith("vkclouds.gpu") or target in (
                "vkclouds.errors",
                "vkclouds._version",
                "vkclouds.extras",
                "vkclouds.spirv_reflect",
            ), f"{_name(path)} imports {target} at line {line}"


@pytest.mark.parametrize("path", sorted((PACKAGE / "scene").glob("*.py")), ids=lambda p: _name(p))
def test_scene_is_pure_numpy(path):
    for target, line, _ in _imports(path):
        assert not target.startswith(("vkclouds.gpu", "vkclouds.renderer", "vulkan")), f"{_name(path)} imports {target} at line {line}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: _name(p))
def test_no_function_level_imports(path):
    """Imports sit at the top of a module, except optional heavy dependencies (LAZY) and
    ``try: import X except ImportError`` guards around them."""
    tree = ast.parse(path.read_text())
    guarded = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try):
            caught = [n for h in node.handlers if h.type is not None for n in (h.type.elts if isinstance(h.type, ast.Tuple) else [h.type])]
            if any(isinstance(n, ast.Name) and n.id in ("ImportError", "ModuleNotFoundError") for n in caught):
                guarded |= {id(n) for n in ast.walk(node)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom) and node.col_offset > 0 and id(node) not in guarded:
            mod = node.module if isinstance(node, ast.ImportFrom) else node.names[0].name
            assert mod.split(".")[0] in LAZY, f"{_name(path)} imports {mod} inside a function (line {node.lineno})"


def test_no_callable_modules():
    """vkclouds.render and vkclouds.noise are plain functions: help() and type checkers see their
    real signatures; the subpackages have names of their own (renderer, worley)."""
    import vkclouds

    for fn, arg in ((vkclouds.render, "width"), (vkclouds.noise, "cells")):
        assert inspect.isfunction(fn), fn
        assert arg in inspect.signature(fn).parameters and fn.__doc__
    for path in _modules():
        assert "__class__ = " not in path.read_text(), f"{_name(path)} swaps a module's class"


def test_layers_documented():
    """docs/ARCHITECTURE.md's package map names every module and subpackage."""
    doc = (PACKAGE.parent / "docs" / "ARCHITECTURE.md").read_text()
    for path in sorted(PACKAGE.iterdir()):
        if path.name.startswith("__") or path.name.startswith("_") or path.suffix not in (".py", ""):
            continue
        if path.is_dir() and not (path / "__init__.py").exists():
            continue
        name = path.name + ("/" if path.is_dir() else "")
        assert f"  {name}" in doc, f"docs/ARCHITECTURE.md's package map lacks {name}"
