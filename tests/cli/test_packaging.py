"""The sdist as users meet it: it carries the GLSL, tools/ and the committed SPIR-V, so the SPIR-V
can be rebuilt and checked from it alone."""

from __future__ import annotations

import subprocess
import sys
import tarfile

from support import ROOT


def test_the_sdist_rebuilds_its_spirv(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "build", "--sdist", "--no-isolation", "--outdir", str(tmp_path), str(ROOT)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (sdist,) = tmp_path.glob("vkclouds-*.tar.gz")
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
        tar.extractall(tmp_path / "x", filter="data")
    for want in (
        "LICENSE",
        "tools/compile_shaders.py",
        "glsl/clouds.frag",
        "glsl/include/frame.glsl",
        "glsl/include/cull_contract.glsl",
        "spirv/cull.comp.spv",
        "vkclouds/py.typed",
        "vkclouds/presets/default.toml",
    ):
        assert want in names, want
    assert {p.name for p in (ROOT / "glsl").iterdir() if p.is_file()} <= {n.split("/")[-1] for n in names if n.startswith("glsl/")}
    (unpacked,) = (tmp_path / "x").iterdir()
    check = subprocess.run([sys.executable, "tools/compile_shaders.py", "--check"], cwd=unpacked, capture_output=True, text=True)
    assert check.returncode == 0 and "OK" in check.stdout, check.stdout + check.stderr
