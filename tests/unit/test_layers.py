"""The package's layering, one way: foundation -> config -> engine (gpu, worley, scene, renderer)
-> the Python API -> the jobs, the viewer, the CLI (docs/ARCHITECTURE.md). Read from the
source's imports: every import at any depth, relative ones resolved against their package, and
``importlib.import_module`` / ``__import__`` of a literal name. A new import that points up, or
closes a cycle through any number of modules, fails here; the meta-tests plant each kind of
violation in a copy of the tree and expect these checks to find it."""

from __future__ import annotations

import ast
import functools
import inspect
import shutil
from pathlib import Path

import pytest
from support import ROOT

PACKAGE = ROOT / "vkclouds"


# the rank of each module (a prefix names a subpackage); a module imports only its own rank or
# below. The clients are ranked among themselves: cli > viewer > jobs, bench > api.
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
    "vkclouds.vdb": 1,
    "vkclouds._openvdb_helper": 0,  # (run as a script by another Python: it imports nothing of vkclouds)
    "vkclouds.spirv_reflect": 1,
    "vkclouds.noise_params": 2,
    "vkclouds.config": 2,
    "vkclouds.presets": 2,
    "vkclouds.exports": 2,
    "vkclouds.meshfiles": 2,
    "vkclouds.weather": 2,
    "vkclouds.gpu": 3,
    "vkclouds.worley": 3,
    "vkclouds.scene": 3,
    "vkclouds.renderer": 3,
    "vkclouds.api": 4,
    "vkclouds": 5,  # the package root names the API lazily: nothing below the clients imports it
    "vkclouds.jobs": 6,
    "vkclouds.bench": 6,
    "vkclouds.bake": 6,
    "vkclouds.volume_bake": 6,
    "vkclouds.preview": 5,  # (jobs names its notes)
    "vkclouds.web": 0,
    "vkclouds.shadercheck": 6,
    "vkclouds.viewer": 7,
    "vkclouds.inspector": 7,
    "vkclouds.cli": 8,
    "vkclouds.__main__": 8,
}


# what a layer may not import although its rank would allow it: (importer prefix, forbidden prefixes)
FORBIDDEN = (
    # the CLI maps flags to jobs and prints what they return: the engines are the jobs' and the API's
    ("vkclouds.cli", ("vkclouds.gpu", "vkclouds.worley", "vkclouds.renderer")),
    ("vkclouds.__main__", ("vkclouds.gpu", "vkclouds.worley", "vkclouds.renderer")),
    # the scene describes the world in numpy: no Vulkan, no GPU noise, no renderer
    ("vkclouds.scene", ("vkclouds.gpu", "vkclouds.renderer", "vkclouds.worley", "vulkan")),
    # gpu/ is a service layer: it knows Vulkan, not the renderer, the noise or the commands
    (
        "vkclouds.gpu",
        ("vkclouds.config", "vkclouds.presets", "vkclouds.worley", "vkclouds.scene", "vkclouds.renderer", "vkclouds.api", "vkclouds.schema"),
    ),
)


# third-party modules a function may import on first use: optional extras and heavy codecs
LAZY = {"glfw", "imageio", "imageio_ffmpeg", "sarif_om", "jschema_to_python", "OpenEXR", "Imath", "trimesh", "pyopenvdb"}


def _name(path: Path, package: Path = PACKAGE) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _rank(module: str) -> int:
    best = None
    for prefix in RANKS:
        if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > len(best)):
            best = prefix
    assert best is not None, f"{module} has no rank in tests/unit/test_layers.py: place it in a layer"
    return RANKS[best]


def _modules(package: Path = PACKAGE):
    return sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)


def _is_module(package: Path, dotted: str) -> bool:
    """Whether ``dotted`` (vkclouds.x.y) is a module or a subpackage of the tree at ``package``."""
    rel = Path(*dotted.split(".")[1:]) if "." in dotted else Path()
    base = package / rel
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def _absolute(me: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute name a ``from`` import of ``level`` dots and ``module`` means in module ``me``."""
    if level == 0:
        return module or ""
    parts = me.split(".") if is_package else me.split(".")[:-1]
    base = parts[: len(parts) - (level - 1)] if level > 1 else parts
    return ".".join(base + ([module] if module else []))


@functools.lru_cache(maxsize=1024)
def _parse(text: str) -> ast.Module:
    """(the meta-tests' copies of the tree parse once: only the planted file is new text)"""
    return ast.parse(text)


def _imports(path: Path, package: Path = PACKAGE):
    """(imported module, line, at module level) for every import of ``path``: absolute and
    relative imports (a ``from`` import of a submodule names the submodule) and
    ``importlib.import_module`` / ``__import__`` calls with a literal name."""
    tree = _parse(path.read_text())
    me = _name(path, package)
    is_package = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(me, is_package, node.level, node.module)
            if base == "vkclouds" or base.startswith("vkclouds."):
                targets = [f"{base}.{a.name}" if _is_module(package, f"{base}.{a.name}") else base for a in node.names]
            else:
                targets = [base]
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
            f = node.func
            called = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if called not in ("import_module", "__import__"):
                continue
            targets = [node.args[0].value]
        else:
            continue
        for t in targets:
            yield t, node.lineno, node.col_offset == 0


def _ours(target: str) -> bool:
    return target == "vkclouds" or target.startswith("vkclouds.")


def rank_violations(package: Path = PACKAGE) -> list[str]:
    out = []
    for path in _modules(package):
        me = _name(path, package)
        mine = _rank(me)
        for target, line, _ in _imports(path, package):
            if _ours(target) and _rank(target) > mine:
                out.append(f"{me} (layer {mine}) imports {target} (layer {_rank(target)}) at line {line}")
            for who, banned in FORBIDDEN:
                if (me == who or me.startswith(who + ".")) and any(target == b or target.startswith(b + ".") for b in banned):
                    out.append(f"{me} imports {target} at line {line}: {who} may not import {', '.join(banned)}")
    return out


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the vkclouds modules it imports, at any depth. Importing ``a.b.c`` runs the
    packages ``a`` and ``a.b`` first, so those are edges too, but for the importer's own
    packages (already running when it is imported)."""
    graph: dict[str, set[str]] = {}
    for path in _modules(package):
        me = _name(path, package)
        edges = graph.setdefault(me, set())
        own = {".".join(me.split(".")[:k]) for k in range(1, me.count(".") + 2)}
        for target, _, _ in _imports(path, package):
            if not _ours(target):
                continue
            parts = target.split(".")
            while not _is_module(package, ".".join(parts)) and len(parts) > 1:  # a name of a module, not a module
                parts.pop()
            for k in range(1, len(parts) + 1):
                t = ".".join(parts[:k])
                if t not in own and t != me:
                    edges.add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``graph``: its strongly connected components of two or more modules
    (Tarjan's algorithm, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    scc = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        scc.append(w)
                        if w == v:
                            break
                    if len(scc) > 1:
                        out.append(sorted(scc))
    return out


def violations(package: Path = PACKAGE) -> list[str]:
    """Every layering violation of the tree at ``package``: imports that point up or into a
    forbidden layer, and import cycles."""
    return rank_violations(package) + [f"an import cycle: {' <-> '.join(c)}" for c in cycles(import_graph(package))]


def test_imports_point_down():
    assert rank_violations() == []


def test_no_import_cycle():
    """No cycle through any number of modules, function-level imports included."""
    assert cycles(import_graph()) == []


# each kind of violation the checks above must find, planted in a copy of the tree:
# (file, text added to it, what the failure names)
PLANTED = {
    "a cycle between two modules of one rank": ("worley/volume.py", "from vkclouds.renderer import clouds\n", "an import cycle"),
    "a relative import": ("scene/plane.py", "from ..worley import volume\n", "vkclouds.scene.plane imports vkclouds.worley.volume"),
    "a client importing a higher client": ("bench.py", "from vkclouds import viewer\n", "vkclouds.bench (layer 6) imports vkclouds.viewer (layer 7)"),
    "an importlib import": (
        "config.py",
        "import importlib\napi = importlib.import_module('vkclouds.api')\n",
        "vkclouds.config (layer 2) imports vkclouds.api",
    ),
    "the CLI importing an engine": ("cli.py", "from vkclouds.gpu import Context\n", "vkclouds.cli imports vkclouds.gpu"),
    "a function-level import cycle": (
        "errors.py",
        "def _late():\n    from vkclouds import config\n",
        "vkclouds.errors (layer 0) imports vkclouds.config (layer 2)",
    ),
}


@pytest.mark.parametrize("case", PLANTED)
def test_the_checks_find_a_planted_violation(tmp_path, case):
    """The meta-test: the tree as it is passes, and each planted violation fails it by name."""
    copy = tmp_path / "vkclouds"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.spv"))
    assert violations(copy) == []
    rel, text, expect = PLANTED[case]
    target = copy / rel
    target.write_text(target.read_text() + "\n" + text)  # (at the end: still the module's top level)
    found = violations(copy)
    assert any(expect in v for v in found), (case, found)


def test_the_cycle_check_sees_a_cycle_of_three():
    """Three modules of one rank importing each other round a ring: no single import points up."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


@pytest.mark.parametrize("path", _modules(), ids=lambda p: _name(p))
def test_no_function_level_imports(path):
    """Imports sit at the top of a module, except optional heavy dependencies (LAZY),
    ``try: import X except ImportError`` guards around them and ``if TYPE_CHECKING:`` blocks."""
    tree = ast.parse(path.read_text())
    guarded = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try):
            caught = [n for h in node.handlers if h.type is not None for n in (h.type.elts if isinstance(h.type, ast.Tuple) else [h.type])]
            if any(isinstance(n, ast.Name) and n.id in ("ImportError", "ModuleNotFoundError") for n in caught):
                guarded |= {id(n) for n in ast.walk(node)}
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            guarded |= {id(n) for n in ast.walk(node)}  # never run: names for type checkers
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
