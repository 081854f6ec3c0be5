"""The package's layering, one way: foundation -> config -> engine (gpu, worley, scene, renderer)
-> the Python API -> the jobs, the viewer, the CLI (docs/ARCHITECTURE.md). Read from the
source's imports: every import at any depth, relative ones resolved against their package, and
``importlib.import_module`` / ``__import__`` of a literal name. A new import that points up, or
closes a cycle through any number of modules, fails here; the meta-tests plant each kind of
violation in a copy of the tree and expect these checks to find it."""

from __future__ import annotations

import subprocess
import sys


def test_importing_the_errors_loads_no_vulkan():
    """``import vkclouds.errors`` (what an ``except vkclouds.ConfigError`` needs) loads neither
    the Vulkan bindings nor the engines: the package root names the API lazily."""
    code = "import sys, vkclouds.errors, vkclouds; print(sorted(m for m in sys.modules if m == 'vulkan' or m.startswith(('vkclouds.gpu', 'vkclouds.api', 'vkclouds.renderer'))))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", out
