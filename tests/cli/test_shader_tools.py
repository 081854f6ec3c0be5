"""tools/compile_shaders.py --check and `vkclouds check-shaders` (the users' CI step)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

from support import ROOT, cli


def _tree(tmp_path):
    shutil.copytree(ROOT / "glsl", tmp_path / "glsl")
    shutil.copytree(ROOT / "spirv", tmp_path / "spirv")
    return tmp_path / "glsl", tmp_path / "spirv"


def _check(glsl, spirv):
    return subprocess.run(
        [sys.executable, str(ROOT / "tools" / "compile_shaders.py"), "--check", "--glsl", str(glsl), "--spirv", str(spirv)],
        capture_output=True,
        text=True,
    )


def test_committed_spirv_is_in_sync():
    proc = _check(ROOT / "glsl", ROOT / "spirv")
    assert proc.returncode == 0, proc.stderr
    assert "OK" in proc.stdout


def test_check_detects_stale_missing_and_orphaned_spirv(tmp_path):
    glsl, spirv = _tree(tmp_path)
    src = glsl / "fma.comp"
    src.write_text(src.read_text().replace("x + 0.7", "x + 0.75"))
    (spirv / "noise.comp.spv").unlink()
    (spirv / "old.frag.spv").write_bytes((spirv / "fma.comp.spv").read_bytes())
    proc = _check(glsl, spirv)
    assert proc.returncode == 1
    assert "fma.comp.spv: stale" in proc.stderr
    assert "noise.comp.spv: missing" in proc.stderr
    assert "old.frag.spv: orphaned" in proc.stderr


def test_compile_is_deterministic_and_writes_every_module(tmp_path):
    glsl, _ = _tree(tmp_path)
    out1, out2 = tmp_path / "a", tmp_path / "b"
    for out in (out1, out2):
        proc = subprocess.run(
            [sys.executable, str(ROOT / "tools" / "compile_shaders.py"), "--glsl", str(glsl), "--spirv", str(out)], capture_output=True, text=True
        )
        assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out1.glob("*.spv"))
    assert names == sorted(f"{p.name}.spv" for p in glsl.iterdir() if p.is_file())
    for n in names:
        assert (out1 / n).read_bytes() == (out2 / n).read_bytes() == (ROOT / "spirv" / n).read_bytes()


def test_check_shaders_passes_on_our_glsl(ctx):
    proc = cli("check-shaders", ROOT / "glsl")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    n = len([p for p in (ROOT / "glsl").iterdir() if p.is_file()])
    assert f"OK, all {n} shader(s)" in proc.stdout and f"driver checks on {ctx.device_name}" in proc.stdout


BROKEN = """#version 450
layout(local_size_x = 1) in;
void main() {
    float x = 1.0;
    x = y + 2.0;
}
"""


def test_syntax_error_reported_with_file_and_line(tmp_path):
    (tmp_path / "good.comp").write_text("#version 450\nlayout(local_size_x = 1) in;\nvoid main() {}\n")
    bad = tmp_path / "broken.comp"
    bad.write_text(BROKEN)
    proc = cli("check-shaders", tmp_path)
    assert proc.returncode == 1
    lines = proc.stdout.splitlines()
    assert any(ln.startswith(f"{bad}:5: error: ") and "'y'" in ln and "undeclared identifier" in ln for ln in lines), proc.stdout
    assert "FAIL, 1 of 2 shader(s)" in proc.stdout
    proc = cli("check-shaders", "--json", tmp_path)
    data = json.loads(proc.stdout)
    assert proc.returncode == 1 and data["passed"] == 1 and data["failed"] == 1
    diag = [f for f in data["files"] if not f["ok"]][0]["diagnostics"][0]
    assert diag["path"] == str(bad) and diag["line"] == 5 and diag["severity"] == "error" and diag["step"] == "compile"


def test_missing_include_is_an_error_at_the_include_line(tmp_path):
    src = tmp_path / "inc.frag"
    src.write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "nope.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(1.0); }\n"
    )
    proc = cli("check-shaders", src)
    assert proc.returncode == 1
    assert any(ln.startswith(f"{src}:3: error: ") and "nope.glsl" in ln for ln in proc.stdout.splitlines()), proc.stdout


def test_include_dirs_and_defines(tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "k.glsl").write_text("const float K = 2.0;\n")
    src = tmp_path / "d.frag"
    src.write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "k.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(K * SCALE); }\n"
    )
    assert cli("check-shaders", src).returncode == 1  # neither include dir nor macro
    proc = cli("check-shaders", "-I", tmp_path / "lib", "-D", "SCALE=0.5", src)
    assert proc.returncode == 0, proc.stdout


def test_driver_rejects_what_compiles(tmp_path):
    """A compute shader using more shared memory than the device has passes glslang and
    spirv-val, but creating its module/pipeline with validation on reports it."""
    src = tmp_path / "huge.comp"
    src.write_text(
        "#version 450\nlayout(local_size_x = 64) in;\nshared float big[1048576];\n"
        "layout(set = 0, binding = 0) buffer B { float v[]; } b;\n"
        "void main() { big[gl_LocalInvocationID.x] = 1.0; barrier(); b.v[gl_GlobalInvocationID.x] = big[0]; }\n"
    )
    proc = cli("check-shaders", "--json", src)
    data = json.loads(proc.stdout)
    assert proc.returncode == 1, proc.stdout
    diags = data["files"][0]["diagnostics"]
    assert diags and diags[0]["step"] == "driver" and "validation" in diags[0]["message"]
    assert "maxComputeSharedMemorySize" in diags[0]["message"] and "The Vulkan spec states" not in diags[0]["message"]
    # nothing on stderr but the summary line (it follows the JSON document, on stderr)
    assert proc.stderr.splitlines() == [data["summary"]] and data["summary"].startswith("check-shaders: FAIL")
    proc = cli("check-shaders", "--no-device", src)
    assert proc.returncode == 0, proc.stdout  # compiles and validates; only the device knows


def test_bad_usage_exits_2(tmp_path):
    proc = cli("check-shaders", tmp_path / "nothing-here")
    assert proc.returncode == 2 and "does not exist" in proc.stderr
    (tmp_path / "readme.txt").write_text("x")
    proc = cli("check-shaders", tmp_path)
    assert proc.returncode == 2 and "no shaders (.vert" in proc.stderr and ".hlsl .slang) under" in proc.stderr
    proc = cli("check-shaders")
    assert proc.returncode == 2
