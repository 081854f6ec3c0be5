"""`vkclouds check-shaders` for real shader trees (vkclouds/shadercheck/check.py, vkclouds/shadercheck/report.py):
every stage, linked stage interfaces, variants from a config file, the cache, the CI formats,
closed pipes and include cycles. Most runs skip the device (--no-device) to stay fast; the
device checks have their own tests in tests/cli/test_shader_tools.py."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from support import cli
from support.check_shaders import HEAD, check, include_tree, shader


def test_every_stage_is_checked_and_a_planted_error_found(tmp_path):
    good, bad = tmp_path / "good", tmp_path / "bad"
    good.mkdir()
    bad.mkdir()
    lines = {}
    for stage in HEAD:
        (good / f"ok.{stage}").write_text(shader(stage)[0])
        text, lines[stage] = shader(stage, error=True)
        # both spellings: NAME.STAGE and NAME.STAGE.glsl
        (bad / (f"e_{stage}.{stage}" if stage < "m" else f"e_{stage}.{stage}.glsl")).write_text(text)
    (good / "common.glsl").write_text("// an include file\n")
    (good / "notes.txt").write_text("not a shader\n")
    proc = check("--format", "json", good)
    data = json.loads(proc.stdout)
    assert proc.returncode == 0, proc.stdout
    assert sorted(f["stage"] for f in data["files"]) == sorted(HEAD)
    assert data["skipped_includes"] == 1 and data["skipped_other"] == 1
    assert "skipped 1 include file(s)" in proc.stderr and "1 other file(s)" in proc.stderr
    proc = check(bad)
    assert proc.returncode == 1
    out = proc.stdout.splitlines()
    for stage, line in lines.items():
        name = f"e_{stage}.{stage}" if stage < "m" else f"e_{stage}.{stage}.glsl"
        assert any(ln.startswith(f"{bad / name}:{line}: error: ") and "not_declared_anywhere" in ln for ln in out), (stage, proc.stdout)
    assert out[-1].startswith(f"check-shaders: FAIL, {len(HEAD)} of {len(HEAD)} shader(s)")  # the summary comes last


def test_stage_flag_and_a_named_include_file(tmp_path):
    src = tmp_path / "kernel.cs"
    src.write_text(shader("comp")[0])
    proc = check(src)
    assert proc.returncode == 2 and "cannot tell the stage" in proc.stderr and "--stage" in proc.stderr
    assert check("--stage", "comp", src).returncode == 0
    inc = tmp_path / "lib.glsl"
    inc.write_text("float f() { return 1.0; }\n")
    proc = check(inc)
    assert proc.returncode == 2 and "include file" in proc.stderr


def test_target_env_reaches_glslang_and_spirv_val(tmp_path):
    # ray tracing needs SPIR-V 1.4: not available under Vulkan 1.0
    src = tmp_path / "r.rgen"
    src.write_text(shader("rgen")[0])
    assert check("--target-env", "vulkan1.2", src).returncode == 0
    proc = check("--target-env", "vulkan1.0", src)
    assert proc.returncode == 1 and f"{src}:" in proc.stdout and "vulkan1.0" in proc.stdout.splitlines()[-1]


VERT = """#version 450
layout(location = 0) out vec3 colour;
layout(location = 1) out vec2 uv;
void main() {
    colour = vec3(1.0);
    uv = vec2(0.0);
    gl_Position = vec4(0.0);
}
"""


FRAG = """#version 450
layout(location = 0) in vec4 colour;
layout(location = 1) in vec2 uv;
layout(location = 2) in float fade;
layout(location = 0) out vec4 c;
void main() {
    c = colour * uv.x * fade;
}
"""


def test_linked_stages_report_interface_mismatches_at_the_input(tmp_path):
    (tmp_path / "cube.vert").write_text(VERT)
    frag = tmp_path / "cube.frag"
    frag.write_text(FRAG)
    proc = check(tmp_path)
    assert proc.returncode == 1
    out = proc.stdout.splitlines()
    assert any(ln.startswith(f"{frag}:2: error: ") and "'colour'" in ln and "vec4" in ln and "vec3" in ln for ln in out), proc.stdout
    assert any(ln.startswith(f"{frag}:4: error: ") and "'fade'" in ln and "no matching output" in ln for ln in out), proc.stdout
    assert not any("'uv'" in ln for ln in out)  # the one that matches
    assert "1 program(s) linked" in out[-1]
    # alone, each stage is fine: it is the pair that fails
    other = tmp_path / "other"
    other.mkdir()
    (other / "solo.frag").write_text(FRAG)
    assert check(other).returncode == 0


CONFIG = """
[tool.vkclouds.check-shaders]
include = ["lib"]
defines = ["BASE=1"]

[tool.vkclouds.check-shaders.variants."shaders/*.frag"]
QUALITY = [0, 1, 2]
SHADOWS = ["ON", "OFF"]
"""


VARIANT_FRAG = """#version 450
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#define ON 1
#define OFF 0
layout(location = 0) out vec4 c;
void main() {
#if QUALITY == 2 && SHADOWS == ON
    c = vec4(broken_only_here);
#else
    c = vec4(scale() * float(BASE));
#endif
}
"""


def test_a_variant_that_fails_under_one_define_only(tmp_path):
    (tmp_path / "pyproject.toml").write_text(CONFIG)
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "common.glsl").write_text("float scale() { return 0.5; }\n")
    (tmp_path / "shaders").mkdir()
    src = tmp_path / "shaders" / "lit.frag"
    src.write_text(VARIANT_FRAG)
    line = VARIANT_FRAG.splitlines().index("    c = vec4(broken_only_here);") + 1
    proc = check("--format", "json", "shaders", cwd=tmp_path)
    data = json.loads(proc.stdout)
    assert proc.returncode == 1
    assert len(data["files"]) == 6  # 3 x 2 variants
    failed = [f for f in data["files"] if not f["ok"]]
    assert [f["variant"] for f in failed] == ["QUALITY=2 SHADOWS=ON"]
    msg = failed[0]["diagnostics"][0]
    assert msg["line"] == line and "[QUALITY=2 SHADOWS=ON]" in msg["message"] and "broken_only_here" in msg["message"]
    # -D adds to the config's defines: BASE is defined there, a -D can break every variant
    proc = check("-D", "BASE=undefined_thing", "shaders", cwd=tmp_path)
    assert proc.returncode == 1 and "FAIL, 6 of 6 shader variant(s)" in proc.stdout


def test_the_cache_rechecks_exactly_the_users_of_a_changed_include(tmp_path, monkeypatch):
    monkeypatch.setenv("VKCLOUDS_CACHE_DIR", str(tmp_path / "cache"))
    tree = tmp_path / "src"
    (tree / "include").mkdir(parents=True)
    (tree / "include" / "a.glsl").write_text("float fa() { return 1.0; }\n")
    (tree / "include" / "b.glsl").write_text("float fb() { return 2.0; }\n")
    for name, inc in (("one", "a"), ("two", "a"), ("three", "b")):
        (tree / f"{name}.frag").write_text(
            "#version 450\n#extension GL_GOOGLE_include_directive : require\n"
            f'#include "{inc}.glsl"\nlayout(location = 0) out vec4 c;\nvoid main() {{ c = vec4(f{inc}()); }}\n'
        )
    first = json.loads(check("--format", "json", tree).stdout)
    assert first["ok"] and first["cached"] == 0
    t0 = time.perf_counter()
    warm = check("--format", "json", tree)
    elapsed = time.perf_counter() - t0
    data = json.loads(warm.stdout)
    assert data["cached"] == 3 and elapsed < 3.0  # the benchmark holds it to 1 s; a test only to "far less than cold"
    # a.glsl changes: exactly one.frag and two.frag are checked again, and the new error is found
    (tree / "include" / "a.glsl").write_text("float fa() { return undefined_now; }\n")
    again = json.loads(check("--format", "json", tree).stdout)
    by_name = {f["path"].rsplit("/", 1)[-1]: f for f in again["files"]}
    assert not by_name["one.frag"]["cached"] and not by_name["two.frag"]["cached"] and by_name["three.frag"]["cached"]
    assert not by_name["one.frag"]["ok"] and by_name["three.frag"]["ok"]
    assert any("a.glsl" in d["path"] and "undefined_now" in d["message"] for d in by_name["one.frag"]["diagnostics"])
    # --no-cache checks everything and stores nothing new
    fresh = json.loads(check("--format", "json", "--no-cache", tree).stdout)
    assert fresh["cached"] == 0


def test_include_cycles_are_errors_naming_the_cycle(tmp_path):
    (tmp_path / "a.glsl").write_text('#include "b.glsl"\n')
    (tmp_path / "b.glsl").write_text('#include "a.glsl"\n')
    main = tmp_path / "m.frag"
    main.write_text('#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "a.glsl"\nvoid main() {}\n')
    t0 = time.perf_counter()
    proc = check(main)
    assert time.perf_counter() - t0 < 20
    assert proc.returncode == 1
    assert f"{tmp_path / 'b.glsl'}:1: error: #include cycle: a.glsl -> b.glsl -> a.glsl (in a file included from m.frag)" in proc.stdout, proc.stdout


def broken_tree(tmp_path):
    (tmp_path / "good.comp").write_text(shader("comp")[0])
    (tmp_path / "bad.frag").write_text(shader("frag", error=True)[0])
    return tmp_path


def test_json_github_sarif_and_junit_parse_back(tmp_path):
    tree = broken_tree(tmp_path)
    bad_line = shader("frag", error=True)[1]
    data = json.loads(check("--format", "json", tree).stdout)
    assert data["failed"] == 1 and data["passed"] == 1
    gh = check("--format", "github", tree)
    ann = [ln for ln in gh.stdout.splitlines() if ln.startswith("::")]
    m = re.fullmatch(r"::error file=([^,]+),line=(\d+),title=check-shaders compile::(.*)", ann[0])
    assert m is not None, ann
    assert m.group(1) == str(tree / "bad.frag") and int(m.group(2)) == bad_line and "not_declared_anywhere" in m.group(3)
    assert gh.stdout.splitlines()[-1].startswith("check-shaders: FAIL")  # the summary last
    proc = check("--format", "sarif", tree, cwd=tmp_path)
    log = json.loads(proc.stdout)
    assert log["version"] == "2.1.0" and log["$schema"].endswith("sarif-2.1.0.json")
    run = log["runs"][0]
    assert run["tool"]["driver"]["name"] == "vkclouds check-shaders"
    rule_ids = {r["id"] for r in run["tool"]["driver"]["rules"]}
    res = run["results"]
    assert res and all(r["ruleId"] in rule_ids and r["level"] in ("error", "warning") for r in res)
    loc = res[0]["locations"][0]["physicalLocation"]
    assert loc["artifactLocation"] == {"uri": "bad.frag", "uriBaseId": "%SRCROOT%"} and loc["region"]["startLine"] == bad_line
    assert run["originalUriBaseIds"]["%SRCROOT%"]["uri"].startswith("file://")
    assert proc.stderr.strip().splitlines()[-1].startswith("check-shaders: FAIL")
    junit = ET.fromstring(check("--format", "junit", tree).stdout)
    suite = junit.find("testsuite")
    cases = suite.findall("testcase")
    assert int(suite.get("tests")) == 2 == len(cases) and int(suite.get("failures")) == 1
    failed = [c for c in cases if c.find("failure") is not None]
    assert [c.get("name") for c in failed] == ["bad.frag"] and "not_declared_anywhere" in failed[0].find("failure").text


def test_a_closed_pipe_ends_quietly(tmp_path):
    for i in range(400):  # a JSON document far larger than a pipe's buffer
        (tmp_path / f"s{i:03}.comp").write_text(shader("comp")[0])
    proc = subprocess.Popen(
        [sys.executable, "-m", "vkclouds", "check-shaders", "--no-device", "--format", "json", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.read(100)
    proc.stdout.close()  # what `| head -c 100` does
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) in (0, 1)
    assert "Error" not in err and "Traceback" not in err, err


@pytest.mark.parametrize("jobs", ["1", "3"])
def test_output_order_is_stable_whatever_the_parallelism(tmp_path, jobs):
    for i in range(12):
        (tmp_path / f"f{i:02}.frag").write_text(shader("frag", error=i % 3 == 0)[0])
    proc = check("-j", jobs, "--no-cache", tmp_path)
    paths = [ln.split(":", 1)[0] for ln in proc.stdout.splitlines()[:-1]]
    assert paths == sorted(paths) and len(set(paths)) == 4


PIPE_VERT = """#version 450
layout(location = 0) in vec3 pos;
layout(location = 1) in ivec2 id;
layout(location = 0) out vec4 col;
layout(set = 1, binding = 0) uniform U { mat4 m; } u;
void main() { col = vec4(id, 0, 1); gl_Position = u.m * vec4(pos, 1.0); }
"""


PIPE_FRAG = """#version 450
layout(location = 0) in vec4 col;
layout(location = 0) out vec4 o;
layout(location = 2) out uvec4 ids;
layout(set = 0, binding = 1) uniform sampler2D tex;
layout(push_constant) uniform P { float k; } pc;
void main() { o = col * texture(tex, vec2(0.5)) * pc.k; ids = uvec4(1); }
"""


def test_a_program_becomes_a_graphics_pipeline_on_the_device(ctx, tmp_path):
    """Two sets, a sampler, push constants, integer inputs and outputs, a gap in the outputs: a
    real pipeline with a reflected layout and a render pass is made and accepted. A push
    constant block larger than the device allows compiles, validates and links; the device
    check of its stage says so (once: its program is not built on top)."""
    good = tmp_path / "good"
    good.mkdir()
    (good / "p.vert").write_text(PIPE_VERT)
    (good / "p.frag").write_text(PIPE_FRAG)
    proc = cli("check-shaders", "--no-cache", good)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"driver checks on {ctx.device_name}" in proc.stdout
    bad = tmp_path / "bad"
    bad.mkdir()
    n = ctx.limits.maxPushConstantsSize // 16 + 8
    (bad / "big.vert").write_text(
        f"#version 450\nlayout(push_constant) uniform P {{ vec4 v[{n}]; }} pc;\nvoid main() {{ gl_Position = pc.v[gl_VertexIndex]; }}\n"
    )
    (bad / "big.frag").write_text("#version 450\nlayout(location = 0) out vec4 o;\nvoid main() { o = vec4(1.0); }\n")
    proc = cli("check-shaders", "--no-cache", bad)
    assert proc.returncode == 1
    (line,) = [ln for ln in proc.stdout.splitlines() if "push-constant block" in ln]
    assert line.startswith(f"{bad / 'big.vert'}:1: error: the push-constant block `P` of the vert stage is"), proc.stdout
    assert f"allows {ctx.limits.maxPushConstantsSize}" in line
    assert check(bad).returncode == 0  # without the device nothing can tell


MESH_TASK = """#version 460
#extension GL_EXT_mesh_shader : require
layout(local_size_x = 1) in;
struct Payload { uint base; };
taskPayloadSharedEXT Payload p;
void main() {
    p.base = gl_WorkGroupID.x;
    EmitMeshTasksEXT(1, 1, 1);
}
"""


MESH_MESH = """#version 460
#extension GL_EXT_mesh_shader : require
layout(local_size_x = 1) in;
layout(triangles, max_vertices = 3, max_primitives = 1) out;
struct Payload { uint base; };
taskPayloadSharedEXT Payload p;
layout(set = 0, binding = 0) uniform U { vec4 shift; } u;
layout(location = 0) out vec3 colour[];
void main() {
    SetMeshOutputsEXT(3, 1);
    gl_MeshVerticesEXT[0].gl_Position = vec4(-1, -1, 0, 1) + u.shift;
    gl_MeshVerticesEXT[1].gl_Position = vec4(3, -1, 0, 1);
    gl_MeshVerticesEXT[2].gl_Position = vec4(-1, 3, 0, 1);
    colour[0] = vec3(p.base);
    colour[1] = vec3(1.0);
    colour[2] = vec3(0.0);
    gl_PrimitiveTriangleIndicesEXT[0] = uvec3(0, 1, 2);
}
"""


MESH_FRAG = """#version 460
layout(location = 0) in vec3 colour;
layout(set = 0, binding = 0) %s;
layout(location = 0) out vec4 c;
void main() { c = vec4(colour, 1.0) * s.k; }
"""


RAYGEN = """#version 460
#extension GL_EXT_ray_tracing : require
layout(set = 0, binding = 0) uniform accelerationStructureEXT scene;
layout(set = 0, binding = 1, rgba8) uniform image2D img;
layout(location = 0) rayPayloadEXT vec3 hit;
void main() {
    traceRayEXT(scene, gl_RayFlagsOpaqueEXT, 0xff, 0, 0, 0, vec3(0.0), 0.0, vec3(0.0, 0.0, 1.0), 100.0, 0);
    imageStore(img, ivec2(gl_LaunchIDEXT.xy), vec4(hit, 1.0));
}
"""


MISS = """#version 460
#extension GL_EXT_ray_tracing : require
layout(location = 0) rayPayloadInEXT vec3 hit;
void main() { hit = vec3(0.2, 0.3, 0.8); }
"""


CLOSEST_HIT = """#version 460
#extension GL_EXT_ray_tracing : require
layout(location = 0) rayPayloadInEXT vec3 hit;
%s
hitAttributeEXT vec2 bary;
void main() { hit = vec3(1.0 - bary.x - bary.y, bary) * %s; }
"""


# the same binding as the other stage's (good), or a storage buffer where it has a uniform
# buffer / a storage image: each module alone is fine, only the pipeline shows the conflict
SAME_UNIFORM = "uniform S { float k; } s"


CLASHING_BUFFER = "buffer S { float k; } s"


def _mesh_and_ray_tracing_tree(root, clash: bool) -> None:
    mesh, ray = root / "mesh", root / "ray"
    mesh.mkdir(parents=True)
    ray.mkdir()
    (mesh / "m.task").write_text(MESH_TASK)
    (mesh / "m.mesh").write_text(MESH_MESH)
    (mesh / "m.frag").write_text(MESH_FRAG % (CLASHING_BUFFER if clash else SAME_UNIFORM))
    (mesh / "alone.mesh").write_text(MESH_MESH.replace("colour[0] = vec3(p.base);", "colour[0] = vec3(0.5);"))
    # samples name ray-tracing shaders by role: the folder is the program
    (ray / "raygen.rgen").write_text(RAYGEN)
    (ray / "miss.rmiss").write_text(MISS)
    # the raygen has its storage image at binding 1
    (ray / "closesthit.rchit").write_text(CLOSEST_HIT % ((f"layout(set = 0, binding = 1) {CLASHING_BUFFER};", "s.k") if clash else ("", "1.0")))


def test_mesh_and_ray_tracing_programs_become_pipelines_where_the_device_has_them(tmp_path):
    """On a device with VK_EXT_mesh_shader / VK_KHR_ray_tracing_pipeline, check-shaders builds
    a mesh pipeline (task + mesh + frag, and a mesh shader alone) and a ray-tracing pipeline
    (the folder's raygen, miss and closest-hit shaders) with validation on, so a binding the
    stages disagree on is an error; elsewhere each file says it was not checked on the device."""
    good, bad = tmp_path / "good", tmp_path / "bad"
    _mesh_and_ray_tracing_tree(good, clash=False)
    _mesh_and_ray_tracing_tree(bad, clash=True)
    assert check(good).returncode == 0 and check(bad).returncode == 0  # glslang, spirv-val and the linker see nothing
    proc = cli("check-shaders", "--no-cache", "--format", "json", good)
    data = json.loads(proc.stdout)
    if not data["device"]:
        pytest.skip(f"no device for the driver checks: {data['note']}")
    by_name = {f["path"].rsplit("/", 1)[1]: f for f in data["files"]}
    for kind, names, ext in (
        ("graphics", ("m.task", "m.mesh", "m.frag"), "VK_EXT_mesh_shader"),
        ("ray tracing", ("raygen.rgen", "closesthit.rchit", "miss.rmiss"), "VK_KHR_ray_tracing_pipeline"),
    ):
        stages = [n for n in names if not n.endswith(".frag")]
        if all(by_name[n]["not_checked"] for n in stages):
            assert proc.returncode == 0, proc.stdout + proc.stderr
            for n in stages:
                assert re.fullmatch(rf"not checked on this device: .+ has (no|the features of) {ext}", by_name[n]["not_checked"])
            continue
        assert not any(by_name[n]["not_checked"] or by_name[n]["diagnostics"] for n in names), proc.stdout
        bad_proc = cli("check-shaders", "--no-cache", "--format", "json", bad)
        bad_data = json.loads(bad_proc.stdout)
        assert bad_proc.returncode == 1
        first = next(f for f in bad_data["files"] if f["path"].endswith(names[0]))
        msgs = [d["message"] for d in first["diagnostics"] if d["step"] == "driver"]
        assert any(m.startswith(f"the {kind} pipeline {'+'.join(names)}: validation") and "binding" in m.lower() for m in msgs), msgs
    assert proc.returncode == 0, proc.stdout + proc.stderr
    if not by_name["alone.mesh"]["not_checked"]:
        assert data["pipelines_built"] >= 2  # the mesh shader alone is a pipeline too


def test_the_pre_commit_hook_manifest_runs_check_shaders(tmp_path):
    import shlex

    import yaml
    from support import ROOT

    hooks = yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())
    hook = next(h for h in hooks if h["id"] == "check-shaders")
    assert {"id", "name", "entry", "language"} <= set(hook) and hook["language"] == "python"
    for stage in HEAD:  # every stage's files trigger it, and include files (a changed include re-checks its users)
        assert re.search(hook["files"], f"shaders/x.{stage}")
    assert re.search(hook["files"], "shaders/include/common.glsl") and not re.search(hook["files"], "README.md")
    # what pre-commit runs: the entry and the args, in the repository's root
    (tmp_path / "shaders").mkdir()
    (tmp_path / "shaders" / "bad.frag").write_text(shader("frag", error=True)[0])
    argv = shlex.split(hook["entry"])
    assert argv[:2] == ["vkclouds", "check-shaders"]
    proc = cli(*argv[1:], "--no-device", *hook.get("args", []), cwd=tmp_path)
    assert proc.returncode == 1 and "bad.frag" in proc.stdout


def test_check_shaders_toml_and_a_broken_config(tmp_path):
    (tmp_path / "check-shaders.toml").write_text('[variants."*.comp"]\nWIDE = [0, 1]\n')
    (tmp_path / "k.comp").write_text("#version 450\nlayout(local_size_x = 1) in;\nvoid main() {\n#if WIDE\n    wide_only;\n#endif\n}\n")
    data = json.loads(check("--format", "json", "k.comp", cwd=tmp_path).stdout)
    assert [(f["variant"], f["ok"]) for f in data["files"]] == [("WIDE=0", True), ("WIDE=1", False)]
    (tmp_path / "check-shaders.toml").write_text("colour = 1\n")
    proc = check("k.comp", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [
        f"vkclouds: error: {tmp_path / 'check-shaders.toml'}: unknown check-shaders setting 'colour' (known: defines, include, include-directive, language, languages, preamble, programs, spirv-val, target-env, toolchain, variants)"
    ]


def test_a_binding_of_two_types_is_one_diagnostic(tmp_path):
    """A uniform buffer in the .vert and a sampler in the .frag at the same set and binding: the
    layout would hold only one of them and the driver crashed building the pipeline (SIGBUS, no
    output). It is one diagnostic naming both stages, found from reflection before the driver."""
    (tmp_path / "a.vert").write_text("#version 450\nlayout(set=0, binding=0) uniform U { vec4 v; } u;\nvoid main() { gl_Position = u.v; }\n")
    (tmp_path / "a.frag").write_text(
        "#version 450\nlayout(set=0, binding=0) uniform sampler2D t;\nlayout(location=0) out vec4 o;\nvoid main() { o = texture(t, vec2(0.5)); }\n"
    )
    proc = cli("check-shaders", tmp_path, "--no-cache")
    assert proc.returncode == 1, (proc.returncode, proc.stdout, proc.stderr)
    assert "set 0 binding 0 is a uniform buffer in the vert stage but a combined image sampler in the frag stage" in proc.stdout
    assert "a.vert+a.frag" in proc.stdout and "Traceback" not in proc.stderr


def test_validation_warnings_are_warnings(tmp_path):
    """A vertex output no fragment input reads: the layer's performance warning. Off by default
    (it says what could run faster, not that the program is wrong); with --performance-warnings
    a warning that passes; with --werror too, a failure."""
    (tmp_path / "w.vert").write_text(
        "#version 450\nlayout(location=0) out vec4 a;\nlayout(location=1) out vec4 b;\nvoid main() { a = vec4(1); b = vec4(2); gl_Position = vec4(0); }\n"
    )
    (tmp_path / "w.frag").write_text("#version 450\nlayout(location=0) in vec4 a;\nlayout(location=0) out vec4 o;\nvoid main() { o = a; }\n")
    plain = cli("check-shaders", tmp_path, "--no-cache")
    assert plain.returncode == 0 and "OutputNotConsumed" not in plain.stdout, plain.stdout
    perf = cli("check-shaders", tmp_path, "--no-cache", "--performance-warnings")
    assert perf.returncode == 0 and re.search(r"w\.vert:1: warning: .*OutputNotConsumed", perf.stdout), perf.stdout
    strict = cli("check-shaders", tmp_path, "--no-cache", "--performance-warnings", "--werror")
    assert strict.returncode == 1 and re.search(r"w\.vert:1: error: .*OutputNotConsumed", strict.stdout), strict.stdout
    # the cache keeps the runs apart: a warm default run does not replay the warning
    again = cli("check-shaders", tmp_path)
    assert again.returncode == 0 and "OutputNotConsumed" not in again.stdout


def test_junit_skipped_cases_carry_skipped_elements(tmp_path):
    """A file the device cannot check (a mesh shader where there is no VK_EXT_mesh_shader) is a
    <skipped/> test case, so that the suite's skipped="N" counts real elements."""
    (tmp_path / "m.mesh").write_text(
        "#version 450\n#extension GL_EXT_mesh_shader : require\nlayout(local_size_x = 1) in;\n"
        "layout(triangles, max_vertices = 3, max_primitives = 1) out;\n"
        "void main() { SetMeshOutputsEXT(3, 1); gl_MeshVerticesEXT[0].gl_Position = vec4(0.0);\n"
        "gl_MeshVerticesEXT[1].gl_Position = vec4(1.0, 0.0, 0.0, 1.0); gl_MeshVerticesEXT[2].gl_Position = vec4(0.0, 1.0, 0.0, 1.0);\n"
        "gl_PrimitiveTriangleIndicesEXT[0] = uvec3(0, 1, 2); }\n"
    )
    (tmp_path / "c.comp").write_text("#version 450\nlayout(local_size_x = 1) in;\nvoid main() {}\n")
    proc = cli("check-shaders", tmp_path, "--no-cache", "--format", "junit")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    suite = ET.fromstring(proc.stdout).find("testsuite")
    cases = suite.findall("testcase")
    skipped = [c for c in cases if c.find("skipped") is not None]
    assert int(suite.get("skipped")) == len(skipped) and len(cases) == 2
    for c in skipped:
        assert c.find("skipped").get("message").startswith("not checked on this device")
    assert all(c.get("name") != "c.comp" for c in skipped)


def test_an_output_array_takes_a_location_an_element(tmp_path):
    """out ivec4 ids[2] writes locations 0 and 1, as integers: the check's render pass has two
    integer colour attachments (one float attachment for the array made the layer warn of a type
    mismatch and an output no attachment takes, on a correct program)."""
    (tmp_path / "g.vert").write_text("#version 450\nvoid main() { gl_Position = vec4(0.0); }\n")
    (tmp_path / "g.frag").write_text("#version 450\nlayout(location = 0) out ivec4 ids[2];\nvoid main() { ids[0] = ivec4(1); ids[1] = ivec4(2); }\n")
    proc = cli("check-shaders", tmp_path, "--no-cache", "--werror")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 pipeline(s) built" in proc.stdout and "Mismatch" not in proc.stdout


def test_a_push_constant_block_over_the_limit_says_so_plainly(tmp_path):
    """A push-constant block larger than the device's maxPushConstantsSize: one plain line with
    the block's name, its size and the device's limit, not a layer message about member offsets."""
    (tmp_path / "big.comp").write_text(
        "#version 450\nlayout(local_size_x = 1) in;\n"
        "layout(push_constant) uniform CullData { vec4 planes[6]; float weights[300]; } pc;\n"
        "layout(std430, set = 0, binding = 0) buffer Out { float v[]; } o;\n"
        "void main() { o.v[0] = pc.planes[5].w + pc.weights[299]; }\n"
    )
    proc = cli("check-shaders", tmp_path, "--no-cache")
    assert proc.returncode == 1
    assert re.search(r"big\.comp:1: error: the push-constant block `CullData` of the comp stage is 1296 bytes; .* allows \d+$", proc.stdout, re.M), (
        proc.stdout
    )
    assert "offset" not in proc.stdout and "0x" not in proc.stdout


def test_subpass_inputs_get_input_attachments(tmp_path):
    """A fragment shader reading subpassInput and usubpassInput: the check's render pass has an
    input attachment at each index, of the element type (without them: a false
    VUID-VkGraphicsPipelineCreateInfo-renderPass-06038 on a correct deferred-shading program)."""
    (tmp_path / "s.vert").write_text("#version 450\nvoid main() { gl_Position = vec4(0.0); }\n")
    (tmp_path / "s.frag").write_text(
        "#version 450\nlayout(input_attachment_index = 0, set = 0, binding = 0) uniform subpassInput inColor;\n"
        "layout(input_attachment_index = 1, set = 0, binding = 1) uniform usubpassInput inIds;\n"
        "layout(location = 0) out vec4 o;\nvoid main() { o = subpassLoad(inColor) + vec4(subpassLoad(inIds)); }\n"
    )
    proc = cli("check-shaders", tmp_path, "--no-cache", "--werror")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 pipeline(s) built" in proc.stdout


def test_input_attachments_from_reflection(tmp_path):
    from vkclouds.spirv_reflect import input_attachments

    src = tmp_path / "a.frag"
    src.write_text(
        "#version 450\nlayout(input_attachment_index = 2, set = 0, binding = 0) uniform isubpassInput g[2];\n"
        "layout(location = 0) out vec4 o;\nvoid main() { o = vec4(subpassLoad(g[0]) + subpassLoad(g[1])); }\n"
    )
    subprocess.run(["glslangValidator", "-V", "-o", str(tmp_path / "a.spv"), str(src)], check=True, capture_output=True)
    assert input_attachments((tmp_path / "a.spv").read_bytes()) == {2: "int", 3: "int"}


def test_programs_beyond_stems(tmp_path):
    """--list-programs: a folder whose vert and frag have different stems is one program (its lone
    chain); one with two vertex shaders for one fragment shader stays unlinked (the summary counts
    the files in no program); a mesh and a vertex program sharing a stem are two, each with the
    stem's fragment shader, never a mesh stage chained into a vertex stage."""
    vert = "#version 450\nlayout(location=0) out vec4 c;\nvoid main() { c = vec4(1); gl_Position = vec4(0.0); }\n"
    frag = "#version 450\nlayout(location=0) in vec4 c;\nlayout(location=0) out vec4 o;\nvoid main() { o = c; }\n"
    lone, ambiguous, both = tmp_path / "lone", tmp_path / "ambiguous", tmp_path / "both"
    for d in (lone, ambiguous, both):
        d.mkdir()
    (lone / "vert_shader.vert").write_text(vert)
    (lone / "frag_shader.frag").write_text(frag)
    (ambiguous / "x.vert").write_text(vert)
    (ambiguous / "y.vert").write_text(vert)
    (ambiguous / "z.frag").write_text(frag)
    for name in ("p.task", "p.mesh", "p.vert", "p.frag"):
        (both / name).write_text("#version 450\nvoid main() {}\n")  # (listing compiles nothing)
    proc = cli("check-shaders", tmp_path, "--list-programs")
    assert proc.returncode == 0, proc.stderr
    listed = sorted(proc.stdout.splitlines())
    assert listed == sorted(
        [f"{lone}/vert_shader.vert + {lone}/frag_shader.frag", f"{both}/p.task + {both}/p.mesh + {both}/p.frag", f"{both}/p.vert + {both}/p.frag"]
    )
    run = cli("check-shaders", lone, ambiguous, "--no-cache")
    assert run.returncode == 0 and "1 program(s) linked" in run.stdout and "3 stage file(s) in no program" in run.stdout, run.stdout


def test_vulkan13_modules_get_a_vulkan13_device(tmp_path, ctx):
    """--target-env vulkan1.3 modules (SPIR-V 1.6: LocalSizeId, maintenance4 core) are checked on a
    Vulkan 1.3 instance and device with its 1.3 features, where the driver has them; a 1.2-only
    device skips the driver checks with a note saying why, rather than failing every module."""
    (tmp_path / "k.comp").write_text(
        "#version 450\nlayout(local_size_x_id = 0) in;\nlayout(std430, binding = 0) buffer B { float v[]; } b;\n"
        "void main() { b.v[gl_GlobalInvocationID.x] = 1.0; }\n"
    )
    proc = cli("check-shaders", tmp_path, "--no-cache", "--target-env", "vulkan1.3")
    major, minor = (int(x) for x in ctx.report.api_version.split(".")[:2])
    if (major, minor) >= (1, 3):
        assert proc.returncode == 0 and "driver checks on" in proc.stdout, proc.stdout + proc.stderr
        assert "maintenance4" not in proc.stdout
    else:
        assert proc.returncode == 0 and "Vulkan 1.3" in proc.stderr, proc.stdout + proc.stderr


def test_a_driver_crash_is_one_diagnostic_and_the_run_goes_on(tmp_path):
    """The driver checks run in a child process: when the driver dies on one check (here a
    SIGBUS on demand, VKCLOUDS_CHECK_CRASH_ON, on a's vertex module), that check gets one
    diagnostic naming the signal, and a fresh child checks the rest: b's program still meets
    the device, whose limit its push constants break."""
    for stem in ("a", "b"):
        (tmp_path / stem).mkdir()
        (tmp_path / stem / f"{stem}.vert").write_text(shader("vert")[0])
    (tmp_path / "a" / "a.frag").write_text(shader("frag")[0])
    (tmp_path / "b" / "b.frag").write_text(
        "#version 450\nlayout(push_constant) uniform Big { float w[300]; } pc;\n"
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(pc.w[299]); }\n"
    )
    proc = cli("check-shaders", tmp_path, "--no-cache", "--format", "json", env={"VKCLOUDS_CHECK_CRASH_ON": "a.vert"})
    assert proc.returncode == 1, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    files = {Path(f["path"]).name: f for f in json.loads(proc.stdout)["files"]}
    crashed = [d["message"] for d in files["a.vert"]["diagnostics"]]
    assert crashed == [f"the driver crashed (SIGBUS) creating the shader module {tmp_path / 'a' / 'a.vert'}"], crashed
    later = " ".join(d["message"] for f in ("b.vert", "b.frag") for d in files[f]["diagnostics"])
    assert "push-constant block `Big`" in later, files  # found by the new child, after the crash
    assert files["a.frag"]["ok"] and "Traceback" not in proc.stderr


def test_a_cycle_through_include_guards_is_no_cycle(tmp_path):
    """a.glsl and b.glsl include each other behind include guards (#ifndef/#define, #pragma
    once): the preprocessor ends the cycle, so the shader compiles; without guards it is an error."""
    (tmp_path / "a.glsl").write_text('// shared\n#ifndef A_GLSL\n#define A_GLSL\n#include "b.glsl"\nfloat a() { return 1.0; }\n#endif\n')
    (tmp_path / "b.glsl").write_text('#pragma once\n#include "a.glsl"\nfloat b() { return 2.0; }\n')
    main = tmp_path / "m.frag"
    main.write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "a.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(a() + b()); }\n"
    )
    proc = check(main, "--no-cache")
    assert proc.returncode == 0, proc.stdout
    (tmp_path / "b.glsl").write_text('#include "a.glsl"\nfloat b() { return 2.0; }\n')  # b unguarded, a still guarded: fine
    assert check(main, "--no-cache").returncode == 0
    (tmp_path / "a.glsl").write_text('#include "b.glsl"\nfloat a() { return 1.0; }\n')  # neither guarded: a cycle
    proc = check(main, "--no-cache")
    assert proc.returncode == 1 and "#include cycle: a.glsl -> b.glsl -> a.glsl" in proc.stdout, proc.stdout


def test_a_variant_can_leave_a_macro_undefined(tmp_path):
    """false in a variants matrix leaves the macro undefined (-U), even over a config define."""
    (tmp_path / "check-shaders.toml").write_text('defines = ["FOG=1"]\n[variants]\n"*.frag" = { FOG = ["2", false] }\n')
    (tmp_path / "f.frag").write_text(
        "#version 450\nlayout(location = 0) out vec4 c;\nvoid main() {\n#ifdef FOG\n    c = vec4(fog_only_here);\n#else\n    c = vec4(1.0);\n#endif\n}\n"
    )
    proc = check("--format", "json", "--no-cache", "f.frag", cwd=tmp_path)
    files = json.loads(proc.stdout)["files"]
    assert {f["variant"]: f["ok"] for f in files} == {"FOG=2": False, "FOG undefined": True}, files


SCALAR = (
    "#version 450\n#extension GL_EXT_scalar_block_layout : require\nlayout(location = 0) out vec4 c;\n"
    "layout(scalar, set = 0, binding = 0) uniform U { vec3 a; vec3 b; } u;\nvoid main() { c = vec4(u.a + u.b, 1.0); }\n"
)


def test_spirv_val_flags_follow_the_source_and_the_config(tmp_path):
    """layout(scalar) under GL_EXT_scalar_block_layout passes spirv-val with --scalar-block-layout,
    which the shader's extension asks for; a config that names the flags itself is taken at its word."""
    (tmp_path / "s.frag").write_text(SCALAR)
    assert check("s.frag", "--no-cache", cwd=tmp_path).returncode == 0
    (tmp_path / "check-shaders.toml").write_text("spirv-val = []\n")
    proc = check("s.frag", "--no-cache", cwd=tmp_path)
    assert proc.returncode == 1 and "spirv-val" in proc.stdout and "layout" in proc.stdout.lower(), proc.stdout
    (tmp_path / "check-shaders.toml").write_text('spirv-val = ["--scalar-block-layout"]\n')
    assert check("s.frag", "--no-cache", cwd=tmp_path).returncode == 0
    (tmp_path / "check-shaders.toml").write_text('spirv-val = ["--make-it-pass"]\n')
    proc = check("s.frag", cwd=tmp_path)
    assert proc.returncode == 2 and "spirv-val must be a list of spirv-val layout flags" in proc.stderr


def test_a_depfile_for_build_systems(tmp_path):
    (tmp_path / "inc").mkdir()
    (tmp_path / "inc" / "my lib.glsl").write_text("float f() { return 1.0; }\n")
    (tmp_path / "m.frag").write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "my lib.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(f()); }\n"
    )
    (tmp_path / "check-shaders.toml").write_text('include = ["inc"]\n')
    proc = check("m.frag", "--depfile", "out/shaders.d", cwd=tmp_path)
    assert proc.returncode == 2 and "out" in proc.stderr  # its folder must exist: said before any work
    (tmp_path / "out").mkdir()
    assert check("m.frag", "--depfile", "out/shaders.d", cwd=tmp_path).returncode == 0
    text = (tmp_path / "out" / "shaders.d").read_text()
    target, deps = text.split(": ", 1)
    assert target == "out/shaders"
    names = [d.strip().replace("\\ ", " ") for d in re.split(r"(?<!\\) ", deps) if d.strip() not in ("", "\\")]
    assert "m.frag" in names[0] and any(n.endswith("inc/my lib.glsl") for n in names) and any(n.endswith("check-shaders.toml") for n in names)


BARY_VERT = "#version 450\nlayout(location = 0) out vec4 col;\nvoid main() { col = vec4(1.0); gl_Position = vec4(0.0); }\n"


BARY_FRAG = (
    "#version 450\n#extension GL_EXT_fragment_shader_barycentric : require\n"
    "layout(location = 0) pervertexEXT in vec4 col[];\nlayout(location = 0) out vec4 c;\n"
    "void main() { c = col[0] * gl_BaryCoordEXT.x + col[1] * gl_BaryCoordEXT.y + col[2] * gl_BaryCoordEXT.z; }\n"
)


def test_what_a_shader_asks_for_is_judged_against_the_device(tmp_path):
    """A barycentric fragment shader (SPIR-V capability FragmentBarycentricKHR): where the device
    has the feature it is checked, where it lacks it the file is 'not checked on this device:
    ... lacks fragmentShaderBarycentric' (a note, never an error, a JUnit <skipped/>), the same
    alone and in its folder; its pervertexEXT input links with the vertex output."""
    (tmp_path / "p.vert").write_text(BARY_VERT)
    (tmp_path / "p.frag").write_text(BARY_FRAG)
    verdicts = []
    for target in (tmp_path, tmp_path / "p.frag"):
        proc = cli("check-shaders", target, "--no-cache", "--format", "json")
        assert proc.returncode == 0, proc.stdout
        files = {Path(f["path"]).name: f for f in json.loads(proc.stdout)["files"]}
        verdicts.append(files["p.frag"]["not_checked"])
        assert all(not f["diagnostics"] for f in files.values()), files  # no link error, no driver error
    assert verdicts[0] == verdicts[1]
    device = json.loads(proc.stdout)["device"]
    if "llvmpipe" in device:  # lavapipe has no barycentrics
        assert "lacks fragmentShaderBarycentric (VK_KHR_fragment_shader_barycentric) for FragmentBarycentricKHR" in verdicts[0]
        junit = cli("check-shaders", tmp_path, "--no-cache", "--format", "junit").stdout
        case = [c for c in ET.fromstring(junit).iter("testcase") if "p.frag" in c.get("name", "")][0]
        assert case.find("skipped") is not None and "fragmentShaderBarycentric" in case.find("skipped").get("message", "")


def test_programs_named_in_the_config(tmp_path):
    """[programs] in check-shaders.toml: a tessellation program of files with other stems
    (base.vert, displacement.tesc/.tese, base.frag, with a second .tesc the default grouping
    cannot place: a false link error by stems alone), globs allowed; a glob that matches nothing, or two files of one stage, is one line naming it."""
    vert = "#version 450\nlayout(location=0) out vec3 p;\nvoid main() { p = vec3(0); gl_Position = vec4(0.0); }\n"
    tesc = (
        "#version 450\nlayout(vertices = 3) out;\nlayout(location=0) in vec3 p[];\nlayout(location=0) out vec3 q[];\n"
        "void main() { q[gl_InvocationID] = p[gl_InvocationID]; gl_TessLevelInner[0] = 1.0;\n"
        "gl_TessLevelOuter[0] = 1.0; gl_TessLevelOuter[1] = 1.0; gl_TessLevelOuter[2] = 1.0; }\n"
    )
    tese = (
        "#version 450\nlayout(triangles) in;\nlayout(location=0) in vec3 q[];\nlayout(location=0) out vec4 c;\n"
        "void main() { c = vec4(q[0], 1.0); gl_Position = vec4(gl_TessCoord, 1.0); }\n"
    )
    frag = "#version 450\nlayout(location=0) in vec4 c;\nlayout(location=0) out vec4 o;\nvoid main() { o = c; }\n"
    (tmp_path / "shaders").mkdir()
    for name, text in (("base.vert", vert), ("displacement.tesc", tesc), ("displacement.tese", tese), ("base.frag", frag)):
        (tmp_path / "shaders" / name).write_text(text)
    (tmp_path / "shaders" / "extra.tesc").write_text(tesc)  # two tessellation control stages: the default cannot choose
    proc = cli("check-shaders", "shaders", "--no-cache", cwd=tmp_path)  # by stems: base.vert -> base.frag, p vs c
    assert proc.returncode == 1 and "but base.vert writes vec3" in proc.stdout, proc.stdout
    (tmp_path / "check-shaders.toml").write_text('[programs]\nterrain = ["shaders/base.vert", "shaders/displacement.*", "base.frag"]\n')
    listed = cli("check-shaders", "shaders", "--list-programs", cwd=tmp_path).stdout.splitlines()
    assert listed == ["shaders/base.vert + shaders/displacement.tesc + shaders/displacement.tese + shaders/base.frag"], listed
    proc = cli("check-shaders", "shaders", "--no-cache", cwd=tmp_path)
    assert proc.returncode == 0 and "1 program(s) linked" in proc.stdout and "1 pipeline(s) built" in proc.stdout, proc.stdout
    (tmp_path / "check-shaders.toml").write_text('[programs]\nterrain = ["shaders/base.vert", "shaders/missing.tesc"]\n')
    bad = cli("check-shaders", "shaders", "--no-cache", cwd=tmp_path)
    assert bad.returncode == 2 and "programs.terrain: 'shaders/missing.tesc' matches no stage file" in bad.stderr, bad.stderr
    (tmp_path / "shaders" / "other.vert").write_text(vert)
    (tmp_path / "check-shaders.toml").write_text('[programs]\nterrain = ["shaders/*.vert", "base.frag"]\n')
    bad = cli("check-shaders", "shaders", "--no-cache", cwd=tmp_path)
    assert bad.returncode == 2 and "programs.terrain has two vert stages" in bad.stderr, bad.stderr


INCLUDER = '#version 450\n#include "lib.glsl"\nlayout(location = 0) out vec4 c;\nvoid main() {\n    c = vec4(f() + nope);\n}\n'


def test_the_front_end_is_configured_like_the_build(tmp_path):
    """As glslc, #include works without the shader asking for GL_GOOGLE_include_directive (line
    numbers and file names stay the original's); include-directive = false turns that off; a
    preamble prepends what a build system defines, the lines keeping their numbers."""
    (tmp_path / "lib.glsl").write_text("float f() { return 1.0; }\n")
    (tmp_path / "m.frag").write_text(INCLUDER)
    proc = check("m.frag", "--no-cache", cwd=tmp_path)
    assert proc.returncode == 1 and proc.stdout.splitlines()[0] == "m.frag:5: error: 'nope' : undeclared identifier", proc.stdout
    assert "compilation terminated" not in proc.stdout and "GL_GOOGLE" not in proc.stdout  # no follow-on noise
    (tmp_path / "check-shaders.toml").write_text('preamble = "const float nope = 2.0;"\n')
    assert check("m.frag", "--no-cache", cwd=tmp_path).returncode == 0
    (tmp_path / "check-shaders.toml").write_text("include-directive = false\n")
    proc = check("m.frag", "--no-cache", cwd=tmp_path)
    assert proc.returncode == 1 and "m.frag:2: error: '#include' : required extension not requested: GL_GOOGLE_include_directive" in proc.stdout
    (tmp_path / "check-shaders.toml").write_text("include-directive = 1\n")
    assert "include-directive must be true or false" in check("m.frag", cwd=tmp_path).stderr
    # an error inside the included file still names it and the shader it was checked for
    (tmp_path / "check-shaders.toml").unlink()
    (tmp_path / "lib.glsl").write_text("float f( { return 1.0; }\n")
    out = check("m.frag", "--no-cache", cwd=tmp_path).stdout
    assert out.startswith("lib.glsl:1: error:") and "(in a file included from m.frag)" in out, out


def test_middle_stages_of_another_stem_join_the_vertex_program(tmp_path):
    """base.vert + displacement.tesc/.tese + base.frag, and scene.vert + multiview.geom +
    scene.frag (as real sample trees name them): one program each by default, no false link error."""
    vert = "#version 450\nlayout(location=0) out vec3 p;\nvoid main() { p = vec3(0); gl_Position = vec4(0.0); }\n"
    geom = (
        "#version 450\nlayout(triangles) in;\nlayout(triangle_strip, max_vertices = 3) out;\n"
        "layout(location=0) in vec3 p[];\nlayout(location=0) out vec4 c;\n"
        "void main() { for (int i = 0; i < 3; i++) { c = vec4(p[i], 1.0); gl_Position = gl_in[i].gl_Position; EmitVertex(); } }\n"
    )
    frag = "#version 450\nlayout(location=0) in vec4 c;\nlayout(location=0) out vec4 o;\nvoid main() { o = c; }\n"
    (tmp_path / "scene.vert").write_text(vert)
    (tmp_path / "multiview.geom").write_text(geom)
    (tmp_path / "scene.frag").write_text(frag)
    listed = cli("check-shaders", tmp_path, "--list-programs").stdout.splitlines()
    assert listed == [f"{tmp_path}/scene.vert + {tmp_path}/multiview.geom + {tmp_path}/scene.frag"], listed
    proc = cli("check-shaders", tmp_path, "--no-cache")
    assert proc.returncode == 0 and "1 pipeline(s) built" in proc.stdout, proc.stdout
    (tmp_path / "other.vert").write_text(vert)  # two vertex programs: which one the geometry stage joins is unknown
    listed = cli("check-shaders", tmp_path, "--list-programs").stdout.splitlines()
    assert not any("multiview.geom" in line for line in listed), listed


def test_interface_blocks_link_member_by_member(tmp_path):
    """An output block and separate inputs (or the other way) match location by location, each
    member at its own; a member of the wrong type is named."""
    (tmp_path / "b.vert").write_text(
        "#version 450\nlayout(location = 0) out Shading { vec3 normal; vec2 uv; } o;\n"
        "void main() { o.normal = vec3(0); o.uv = vec2(0); gl_Position = vec4(0.0); }\n"
    )
    (tmp_path / "b.frag").write_text(
        "#version 450\nlayout(location = 0) in vec3 normal;\nlayout(location = 1) in vec2 uv;\n"
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(normal, uv.x); }\n"
    )
    proc = check(tmp_path, "--no-cache")
    assert proc.returncode == 0, proc.stdout
    (tmp_path / "b.frag").write_text(
        "#version 450\nlayout(location = 0) in vec3 normal;\nlayout(location = 1) in vec3 uv;\n"
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(normal + uv, 1.0); }\n"
    )
    proc = check(tmp_path, "--no-cache")
    assert proc.returncode == 1 and "input 'uv' (location 1) is vec3 but b.vert writes vec2 ('Shading.uv')" in proc.stdout, proc.stdout


def test_more_descriptors_than_a_stage_may_have_is_judged_by_update_after_bind(tmp_path):
    """A bindless array of 225 textures (as Vulkan-Samples' multi_draw_indirect has): beyond the
    ordinary per-stage limits, the layout is made update-after-bind where the device can, and
    where it cannot the program is 'not checked on this device', never a validation error."""
    (tmp_path / "m.vert").write_text(shader("vert")[0])
    (tmp_path / "m.frag").write_text(
        "#version 450\nlayout(set = 0, binding = 1) uniform sampler2D textures[225];\nlayout(location = 0) out vec4 c;\n"
        "void main() { c = texture(textures[224], vec2(0.5)); }\n"
    )
    proc = cli("check-shaders", tmp_path, "--no-cache", "--format", "json")
    assert proc.returncode == 0, proc.stdout
    data = json.loads(proc.stdout)
    files = {Path(f["path"]).name: f for f in data["files"]}
    assert not files["m.frag"]["diagnostics"] and not files["m.vert"]["diagnostics"]
    if "llvmpipe" in data["device"]:  # lavapipe: 32 samplers a stage, no update-after-bind
        assert "uses 225 descriptors against maxPerStageDescriptorSamplers 32" in files["m.frag"]["not_checked"]


def test_sarif_paths_follow_the_source_root(tmp_path):
    """--source-root: SARIF artifact URIs relative to it, percent-encoded, under %SRCROOT%."""
    pytest.importorskip("sarif_om")
    sub = tmp_path / "my shaders"
    sub.mkdir()
    (sub / "bad #1.frag").write_text(shader("frag", error=True)[0])
    proc = cli("check-shaders", "--no-device", "--format", "sarif", "--source-root", tmp_path, sub)
    log = json.loads(proc.stdout)
    loc = log["runs"][0]["results"][0]["locations"][0]["physicalLocation"]["artifactLocation"]
    assert loc == {"uri": "my%20shaders/bad%20%231.frag", "uriBaseId": "%SRCROOT%"}, loc
    assert log["runs"][0]["originalUriBaseIds"]["%SRCROOT%"]["uri"] == tmp_path.resolve().as_uri() + "/"
    bad = cli("check-shaders", "--no-device", "--format", "sarif", "--source-root", tmp_path / "nowhere", sub)
    assert bad.returncode == 2 and "--source-root" in bad.stderr and "not a folder" in bad.stderr


def _diag_set(proc):
    return sorted((Path(d["path"]).name, d["line"], d["severity"]) for f in json.loads(proc.stdout)["files"] for d in f["diagnostics"])


def test_the_cmeel_toolchain_compiles_in_process_like_glslangvalidator(tmp_path):
    """--toolchain cmeel (glslang 13 as a library): the same verdicts and lines as the system
    glslangValidator on every stage with and without a planted error, an include found through
    the callbacks, -D and -U; and extensions newer than Debian's glslang compile."""
    from vkclouds.shadercheck.toolchain import prefix

    if prefix() is None:
        pytest.skip("the toolchain extra is not installed")
    for st in ("vert", "frag", "comp", "geom", "tesc", "tese"):
        (tmp_path / f"ok_{st}.{st}").write_text(shader(st)[0])
        (tmp_path / f"bad_{st}.{st}").write_text(shader(st, error=True)[0])
    (tmp_path / "lib.glsl").write_text("float f() { return VALUE; }\n")
    (tmp_path / "inc.frag").write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "lib.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() {\n#ifdef GONE\n    c = vec4(gone);\n#else\n    c = vec4(f());\n#endif\n}\n"
    )
    (tmp_path / "check-shaders.toml").write_text('defines = ["VALUE=2.0", "GONE"]\n[variants]\n"inc.frag" = { GONE = [false] }\n')
    runs = [check("--format", "json", "--no-cache", "--toolchain", chain, ".", cwd=tmp_path) for chain in ("system", "cmeel")]
    assert [r.returncode for r in runs] == [1, 1], [r.stderr for r in runs]
    system, cmeel = (_diag_set(r) for r in runs)
    assert system == cmeel and len(system) == 6, (system, cmeel)
    assert {name for name, _, _ in cmeel} == {f"bad_{st}.{st}" for st in ("vert", "frag", "comp", "geom", "tesc", "tese")}
    newer = tmp_path / "newer"
    newer.mkdir()
    (newer / "hit.rchit").write_text(
        "#version 460\n#extension GL_EXT_ray_tracing : require\n#extension GL_EXT_ray_tracing_position_fetch : require\n"
        "layout(location = 0) rayPayloadInEXT vec3 payload;\nvoid main() { payload = gl_HitTriangleVertexPositionsEXT[0]; }\n"
    )
    assert check("newer", "--no-cache", "--toolchain", "system", cwd=tmp_path).returncode == 1  # glslang 11 lacks it
    assert check("newer", "--no-cache", "--toolchain", "cmeel", cwd=tmp_path).returncode == 0


def test_auto_is_the_default_toolchain_and_the_summary_names_the_one_that_ran(tmp_path, monkeypatch):
    """With no --toolchain and no config, the library toolchain runs where its extra is installed
    and the system's glslangValidator otherwise; the summary line says which, and both give the
    same verdicts and lines on a planted-error tree."""
    from vkclouds.shadercheck import toolchain

    if toolchain.prefix() is None:
        pytest.skip("the toolchain extra is not installed")
    for st in ("vert", "frag", "comp"):
        (tmp_path / f"ok_{st}.{st}").write_text(shader(st)[0])
        (tmp_path / f"bad_{st}.{st}").write_text(shader(st, error=True)[0])
    with_extra = check("--format", "json", "--no-cache", ".", cwd=tmp_path)
    report = json.loads(with_extra.stdout)
    assert report["toolchain"] == "cmeel" and "cmeel toolchain (glslang and SPIRV-Tools in process)" in report["summary"], report["summary"]
    monkeypatch.setattr(toolchain, "prefix", lambda: None)  # as without the extra
    without = check("--format", "json", "--no-cache", ".", cwd=tmp_path)
    report = json.loads(without.stdout)
    assert report["toolchain"] == "system" and "system toolchain (glslangValidator and spirv-val on PATH)" in report["summary"], report["summary"]
    assert with_extra.returncode == without.returncode == 1
    assert _diag_set(with_extra) == _diag_set(without) and len(_diag_set(without)) == 3
    assert check("--no-cache", "--toolchain", "system", ".", cwd=tmp_path).stdout.strip().splitlines()[-1].count("system toolchain") == 1


def test_a_missing_toolchain_extra_is_one_line(tmp_path, monkeypatch):
    from vkclouds.errors import ExtraMissing
    from vkclouds.shadercheck import check as check_module
    from vkclouds.shadercheck import toolchain

    monkeypatch.setattr(toolchain, "prefix", lambda: None)
    (tmp_path / "a.frag").write_text(shader("frag")[0])
    with pytest.raises(ExtraMissing, match=r"pip install 'vkclouds\[toolchain\]'"):
        check_module.check_shaders([tmp_path], use_device=False, use_cache=False, toolchain="cmeel", progress=False)


def test_spirv_val_findings_point_at_the_glsl_line(tmp_path):
    """spirv-val counts instructions; check-shaders maps the instruction back to GLSL: through the
    OpLine debug info in force there (modules are compiled with -g), or the declaration of the
    name its disassembly shows (a block's layout: the line declaring the block)."""
    from vkclouds.shadercheck.tools import spirv_line
    from vkclouds.spirv_reflect import instructions

    (tmp_path / "s.frag").write_text(SCALAR.replace("layout(scalar", "\n\nlayout(scalar"))  # the block on line 6
    (tmp_path / "check-shaders.toml").write_text("spirv-val = []\n")
    proc = check("s.frag", "--no-cache", cwd=tmp_path)
    assert proc.returncode == 1 and proc.stdout.startswith("s.frag:6: error: spirv-val:"), proc.stdout
    src = tmp_path / "t.frag"
    src.write_text(
        "#version 450\nlayout(set=0, binding=0) uniform sampler2D t;\nlayout(location = 0) out vec4 c;\n"
        "void main() {\n    vec4 a = vec4(1.0);\n    c = texture(t, a.xy) * a;\n}\n"
    )
    out = tmp_path / "t.spv"
    subprocess.run(["glslangValidator", "-V", "-g", "-o", str(out), str(src)], check=True, capture_output=True)
    code = out.read_bytes()
    sample = next(i for i, (op, _) in enumerate(instructions(code), start=1) if op == 87)  # OpImageSampleImplicitLod
    assert spirv_line(code, sample, "", None, str(src)) == (str(src), 6)


def test_identical_files_share_a_cache_entry_each_under_its_name(tmp_path, monkeypatch):
    """Cached diagnostics are stored without the file's path and labelled with the file that
    asks: a warm run reports two identical broken files each under its own name."""
    cache = tmp_path / "cache"
    env = {"VKCLOUDS_CACHE_DIR": str(cache)}
    (tmp_path / "t").mkdir()
    for name in ("one.frag", "two.frag"):
        (tmp_path / "t" / name).write_text(shader("frag", error=True)[0])
    runs = [cli("check-shaders", "--no-device", "--format", "json", tmp_path / "t", env=env) for _ in range(2)]
    for proc in runs:
        files = json.loads(proc.stdout)["files"]
        assert sorted(Path(d["path"]).name for f in files for d in f["diagnostics"] if d["severity"] == "error") == ["one.frag", "two.frag"], files
    assert json.loads(runs[1].stdout)["cached"] == 2
    assert len(list(cache.rglob("*.json"))) == 1  # one entry for the two


def test_a_driver_message_points_at_the_glsl_line(tmp_path):
    """A layer message quoting spirv-val (an instruction count and its disassembly) maps to the
    GLSL line like spirv-val's own findings; one naming nothing stays on line 1."""
    from vkclouds.shadercheck.check import Job, driver_line

    src = tmp_path / "s.frag"
    src.write_text(SCALAR.replace("layout(scalar", "\n\nlayout(scalar"))
    out = tmp_path / "s.spv"
    subprocess.run(["glslangValidator", "-V", "-g", "-o", str(out), str(src)], check=True, capture_output=True)
    from vkclouds.spirv_reflect import instructions

    job = Job(src, "frag", (), [], [], spirv=out.read_bytes())
    index = next(i for i, (op, _) in enumerate(instructions(job.spirv), start=1) if op == 30)  # OpTypeStruct
    msg = f"Validation Error: [ VUID-VkShaderModuleCreateInfo-pCode-08737 ] line {index}: ... improperly straddling vector\\n  %U = OpTypeStruct %v3float"
    assert driver_line(job, msg) == (str(src), 6)
    assert driver_line(job, "the driver rejected it: VK_ERROR_UNKNOWN") == (str(src), 1)


def test_a_glsl_extension_that_needs_a_feature_is_judged_by_it(tmp_path):
    """GL_EXT_scalar_block_layout leaves no capability in the module, only its
    OpSourceExtension: a device without scalarBlockLayout cannot run it (not checked there)."""
    from vkclouds.shadercheck.needs import unmet

    src, out = tmp_path / "s.frag", tmp_path / "s.spv"
    src.write_text(SCALAR)
    subprocess.run(["glslangValidator", "-V", "-o", str(out), str(src)], check=True, capture_output=True)
    code = out.read_bytes()
    assert unmet(code, set(), set(), (1, 2)) == ["scalarBlockLayout for GL_EXT_scalar_block_layout"]
    assert unmet(code, {"scalarBlockLayout"}, set(), (1, 2)) == []


def test_no_device_to_be_had_marks_every_file_not_checked(tmp_path):
    """Where the device asked for cannot be had (here --gpu naming none; a vulkan1.3 run on a
    Vulkan 1.2 driver is the same), the run says why once and each file is 'not checked'."""
    (tmp_path / "a.frag").write_text(shader("frag")[0])
    proc = cli("check-shaders", tmp_path, "--no-cache", "--gpu", "no-such-gpu-anywhere", "--format", "json")
    assert proc.returncode == 0 and "driver checks skipped" in proc.stderr, proc.stderr
    (only,) = json.loads(proc.stdout)["files"]
    assert only["not_checked"].startswith("not checked on this device:") and "no-such-gpu-anywhere" in only["not_checked"]


@pytest.mark.parametrize("toolchain", ["system", "cmeel"])
def test_check_shaders_includes_that_cannot_be_had_are_diagnostics_under_both_toolchains(tmp_path, toolchain):
    """A missing include, a folder, an <angle> include (its file in an include folder), an
    absolute path and a non-UTF-8 included file: each a file:line error saying why, exit 1 and
    the full report (the fine shader checked too), the same under both toolchains; cmeel's glslang
    aborted the process on the first four (or took the <angle> and absolute ones that
    glslangValidator refuses), glslangValidator on the folder."""
    from vkclouds.shadercheck.toolchain import prefix

    if toolchain == "cmeel" and prefix() is None:
        pytest.skip("the toolchain extra is not installed")
    include_tree(tmp_path)
    proc = check("--format", "json", "--no-cache", "--toolchain", toolchain, ".", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    files = {Path(f["path"]).name: f for f in json.loads(proc.stdout)["files"]}
    assert set(files) == {"missing.frag", "folder.frag", "angle.frag", "absolute.frag", "latin.frag", "fine.frag"}
    assert not files["fine.frag"]["diagnostics"]
    got = {}
    for name, f in files.items():
        if name != "fine.frag":
            (d,) = [d for d in f["diagnostics"] if d["severity"] == "error"]
            got[name] = (Path(d["path"]).name, d["line"], d["message"])
    assert got["missing.frag"][:2] == ("missing.frag", 3) and "missing.glsl (no such file in" in got["missing.frag"][2]
    assert got["angle.frag"][:2] == ("angle.frag", 3) and "angle.glsl (an <angle> include" in got["angle.frag"][2]
    assert got["folder.frag"][:2] == ("folder.frag", 3) and "is a folder, not a file" in got["folder.frag"][2]
    assert got["absolute.frag"][:2] == ("absolute.frag", 3) and "an absolute path" in got["absolute.frag"][2]
    assert got["latin.frag"][:2] == ("latin.glsl", 1) and "not UTF-8 text: byte 0xe9" in got["latin.frag"][2]
    assert "terminate called" not in proc.stderr


@pytest.mark.parametrize("victim", ["ok/tri.frag", "ok/lib.glsl", "c.toml"])
def test_check_shaders_depfile_never_overwrites_an_input(tmp_path, victim):
    """--depfile naming a shader, an include or the config is refused in one line (exit 2), and
    the file keeps its text; before, the depfile replaced it."""
    from support import assert_one_line_error

    (tmp_path / "ok").mkdir()
    (tmp_path / "ok" / "lib.glsl").write_text("const float K = 1.0;\n")
    (tmp_path / "ok" / "tri.frag").write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "lib.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(K); }\n"
    )
    (tmp_path / "c.toml").write_text("defines = []\n")
    before = (tmp_path / victim).read_bytes()
    proc = check("ok", "--config", "c.toml", "--depfile", victim, cwd=tmp_path)
    assert_one_line_error(proc, 2, [f"--depfile {victim} is"])
    assert (tmp_path / victim).read_bytes() == before
    proc = check("ok", "--config", "c.toml", "--depfile", "out.d", cwd=tmp_path)
    assert proc.returncode == 0 and "ok/lib.glsl" in (tmp_path / "out.d").read_text()


def test_check_shaders_never_serves_a_driver_crash_from_the_cache(tmp_path):
    """A crash of the check child is checked again on the next run (not "from the cache"), and
    once the driver stops crashing the shader passes; before, the crash was cached and served."""
    (tmp_path / "a.vert").write_text(shader("vert")[0])
    (tmp_path / "a.frag").write_text(shader("frag")[0])
    crash = {"VKCLOUDS_CHECK_CRASH_ON": "a.vert"}
    for _ in range(2):
        proc = cli("check-shaders", tmp_path, "--format", "json", env=crash)
        assert proc.returncode == 1, proc.stderr[-2000:]
        files = {Path(f["path"]).name: f for f in json.loads(proc.stdout)["files"]}
        assert [d["message"] for d in files["a.vert"]["diagnostics"]] == [
            f"the driver crashed (SIGBUS) creating the shader module {tmp_path / 'a.vert'}"
        ]
        assert not files["a.vert"]["cached"], files["a.vert"]
    proc = cli("check-shaders", tmp_path, "--format", "json")
    assert proc.returncode == 0, proc.stdout[-2000:]
    files = {Path(f["path"]).name: f for f in json.loads(proc.stdout)["files"]}
    assert files["a.vert"]["ok"] and not files["a.vert"]["diagnostics"] and not files["a.vert"]["cached"]
    assert files["a.frag"]["cached"]  # what did not crash is cached as before


def test_check_shaders_retries_a_crash_once_and_warns_when_it_passes(tmp_path):
    """A driver that crashes once on a check, then not: the retry in a fresh child passes, and the
    check carries a warning naming the crash (an error under --werror); nothing of it is cached."""
    (tmp_path / "a.vert").write_text(shader("vert")[0])
    once = {"VKCLOUDS_CHECK_CRASH_ON": "a.vert", "VKCLOUDS_CHECK_CRASH_ONCE": str(tmp_path / "crashed")}
    proc = cli("check-shaders", tmp_path, "--format", "json", env=once)
    assert proc.returncode == 0, proc.stdout[-2000:]
    (f,) = json.loads(proc.stdout)["files"]
    assert [(d["severity"], d["message"]) for d in f["diagnostics"]] == [
        ("warning", f"the driver crashed once (SIGBUS) creating the shader module {tmp_path / 'a.vert'}, then passed on a retry")
    ]
    (tmp_path / "crashed").unlink()
    assert cli("check-shaders", tmp_path, "--werror", "--no-cache", env=once).returncode == 1
    proc = cli("check-shaders", tmp_path, "--format", "json")
    (f,) = json.loads(proc.stdout)["files"]
    assert not f["cached"] and not f["diagnostics"]


def test_check_shaders_interrupted_in_a_driver_check_says_interrupted(tmp_path):
    """SIGINT while the one shader is at the device (the driver check hangs on demand): the
    summary says INTERRUPTED, not OK, the report is not ok, exit 130, and the shader is counted
    as stopped, not as "not checked on this device"."""
    import signal

    (tmp_path / "a.frag").write_text(shader("frag")[0])
    env = {**__import__("os").environ, "VKCLOUDS_CHECK_HANG_ON": "a.frag"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "vkclouds", "check-shaders", "--no-cache", "--format", "json", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 60
    while time.time() < deadline and not (tmp_path / ".hanging").exists():
        time.sleep(0.1)
    assert (tmp_path / ".hanging").exists(), proc.communicate(timeout=5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    summary = [ln for ln in err.splitlines() if ln.startswith("check-shaders:")]
    assert summary and summary[0].startswith("check-shaders: INTERRUPTED after 1 shader(s)"), err
    assert "not checked on this device" not in summary[0] and "1 compiled but stopped before the driver checks" in summary[0]
    report = json.loads(out)
    assert report["interrupted"] and not report["ok"]


def test_check_shaders_variant_names_and_globs_are_checked(tmp_path):
    """A variants matrix naming a macro that is no identifier is refused in one line (exit 2,
    as -D is; it was a "-1:1: error" on every file), and a glob that matches no shader warns."""
    from support import assert_one_line_error

    (tmp_path / "a.frag").write_text(shader("frag")[0])
    (tmp_path / "check-shaders.toml").write_text('[variants]\n"a.frag" = { "-1" = [0, 1] }\n')
    assert_one_line_error(check(".", cwd=tmp_path), 2, ["variants.'a.frag'", "'-1' is no macro name"])
    (tmp_path / "check-shaders.toml").write_text('[variants]\n"b*.frag" = { FOO = [0, 1] }\n"a.frag" = { BAR = [0, 1] }\n')
    proc = check(".", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    warnings = [ln for ln in proc.stderr.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "variants.'b*.frag'" in warnings[0] and "matches no shader checked" in warnings[0], proc.stderr
    assert "a.frag" not in warnings[0].split("in ")[0]


def test_check_shaders_ci_paths_are_relative_to_the_repository(tmp_path):
    """Given absolute paths, --format github names files relative to the working folder (GitHub
    places annotations by repository path); SARIF gives a file outside --source-root an absolute
    file URI with no uriBaseId, and one inside a relative URI under %SRCROOT%."""
    pytest.importorskip("sarif_om")
    repo, other = tmp_path / "repo", tmp_path / "other"
    (repo / "sh").mkdir(parents=True)
    other.mkdir()
    (other / "x.glsl").write_text("float bad = undefined_thing;\n")
    (repo / "sh" / "a.frag").write_text(
        '#version 450\n#extension GL_GOOGLE_include_directive : require\n#include "../../other/x.glsl"\n'
        "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(nope); }\n"
    )
    # (the system toolchain: glslang 11 goes on past the include's error to the shader's own; 13 stops there)
    proc = check("--no-cache", "--toolchain", "system", "--format", "github", repo / "sh", cwd=repo)
    files = sorted(re.findall(r"file=([^,]+),", proc.stdout))
    assert files == [str(other / "x.glsl"), "sh/a.frag"], proc.stdout
    proc = check("--no-cache", "--toolchain", "system", "--format", "sarif", "--source-root", ".", repo / "sh", cwd=repo)
    where = [r["locations"][0]["physicalLocation"]["artifactLocation"] for r in json.loads(proc.stdout)["runs"][0]["results"]]
    assert {"uri": "sh/a.frag", "uriBaseId": "%SRCROOT%"} in where, where
    assert {"uri": (other / "x.glsl").as_uri()} in where, where


def test_check_shaders_a_lone_stage_is_held_to_the_push_constant_limit(tmp_path):
    """A fragment shader alone (in no program) with a 16 KB push-constant block fails on the
    device's limit, as it does inside a program (it passed alone before); in a program the
    stage says it once."""
    body = "#version 450\nlayout(push_constant) uniform Big { float w[4096]; } pc;\nlayout(location = 0) out vec4 c;\nvoid main() { c = vec4(pc.w[4095]); }\n"
    (tmp_path / "lone").mkdir()
    (tmp_path / "lone" / "big.frag").write_text(body)
    proc = cli("check-shaders", tmp_path / "lone", "--no-cache")
    assert proc.returncode == 1, proc.stdout
    assert re.search(r"big\.frag:1: error: the push-constant block `Big` of the frag stage is 16384 bytes; .* allows \d+$", proc.stdout, re.M), (
        proc.stdout
    )
    (tmp_path / "prog").mkdir()
    (tmp_path / "prog" / "p.frag").write_text(body)
    (tmp_path / "prog" / "p.vert").write_text(shader("vert")[0])
    proc = cli("check-shaders", tmp_path / "prog", "--no-cache")
    assert proc.returncode == 1 and proc.stdout.count("push-constant block `Big`") == 1, proc.stdout


def test_check_shaders_a_pipeline_that_crashed_is_not_counted_built(tmp_path):
    (tmp_path / "a.vert").write_text(shader("vert")[0])
    (tmp_path / "a.frag").write_text(shader("frag")[0])
    proc = cli("check-shaders", tmp_path, "--no-cache", env={"VKCLOUDS_CHECK_CRASH_ON": "a.vert+a.frag"})
    assert proc.returncode == 1, proc.stdout
    assert "the driver crashed (SIGBUS) creating the pipeline a.vert+a.frag" in proc.stdout
    assert "pipeline(s) built" not in proc.stdout, proc.stdout
    proc = cli("check-shaders", tmp_path, "--no-cache")
    assert "1 pipeline(s) built" in proc.stdout, proc.stdout


def test_check_shaders_include_diagnostics_agree_between_toolchains(tmp_path):
    from vkclouds.shadercheck.toolchain import prefix

    if prefix() is None:
        pytest.skip("the toolchain extra is not installed")
    include_tree(tmp_path)
    runs = [check("--format", "json", "--no-cache", "--toolchain", chain, ".", cwd=tmp_path) for chain in ("system", "cmeel")]
    msgs = [sorted((Path(d["path"]).name, d["line"], d["message"]) for f in json.loads(r.stdout)["files"] for d in f["diagnostics"]) for r in runs]
    assert msgs[0] == msgs[1]


def test_suggest_programs_proposes_the_chains_whose_interfaces_match_exactly(tmp_path):
    """--suggest-programs compiles every stage file and proposes, as a [programs] block, the chains
    whose outputs are exactly the next stage's inputs (location, component, type, array length):
    a pass-through vertex stage with each of the two fragment stages it feeds, a tessellated
    chain; never a stage that reads another type or length; nothing linked until the block is
    pasted, and then check-shaders links what it says."""
    import tomllib

    vs = "#version 450\nlayout(location = 0) out vec2 uv;\nvoid main() { uv = vec2(0.0); gl_Position = vec4(0.0); }\n"
    fs = "#version 450\nlayout(location = 0) in vec2 uv;\nlayout(location = 0) out vec4 c;\nvoid main() { c = vec4(uv, 0.0, 1.0); }\n"
    post = tmp_path / "post"
    post.mkdir()
    (post / "passthrough.vert").write_text(vs)
    (post / "blur.frag").write_text(fs)
    (post / "tonemap.frag").write_text(fs.replace("uv, 0.0", "uv.yx, 0.0"))
    (post / "normals.frag").write_text(fs.replace("vec2 uv", "vec3 uv").replace("uv, 0.0", "uv.xy, 0.0"))  # another type
    arr = "#version 450\nlayout(location = 1) out float w[2];\nvoid main() { w[0] = 0.0; w[1] = 1.0; gl_Position = vec4(0.0); }\n"
    (post / "weights.vert").write_text(arr)
    (post / "three.frag").write_text(
        "#version 450\nlayout(location = 1) in float w[3];\nlayout(location = 0) out vec4 c;\nvoid main() { c = vec4(w[0] + w[2]); }\n"
    )
    terrain = tmp_path / "terrain"
    terrain.mkdir()
    (terrain / "ground.vert").write_text("#version 450\nlayout(location = 0) out vec3 p;\nvoid main() { p = vec3(0.0); gl_Position = vec4(0.0); }\n")
    (terrain / "patch.tesc").write_text(
        "#version 450\nlayout(vertices = 3) out;\nlayout(location = 0) in vec3 p[];\nlayout(location = 0) out vec3 q[];\n"
        "void main() { q[gl_InvocationID] = p[gl_InvocationID]; gl_TessLevelInner[0] = 1.0; }\n"
    )
    (terrain / "surface.tese").write_text(
        "#version 450\nlayout(triangles) in;\nlayout(location = 0) in vec3 q[];\nlayout(location = 0) out vec3 n;\n"
        "void main() { n = q[0]; gl_Position = vec4(0.0); }\n"
    )
    lit = "#version 450\nlayout(location = 0) in vec3 n;\nlayout(location = 0) out vec4 c;\nvoid main() { c = vec4(n, 1.0); }\n"
    (terrain / "lit.frag").write_text(lit)
    (terrain / "wire.frag").write_text(lit.replace("vec4(n, 1.0)", "vec4(n.x)"))  # two fragment stages: no lone chain
    before = check("--no-cache", ".", cwd=tmp_path)  # the stems link the tessellation stages to the one vertex stage alone
    assert before.returncode == 0 and "1 program(s) linked" in before.stdout.splitlines()[-1] and "8 stage file(s) in no program" in before.stdout, (
        before.stdout
    )
    proc = check("--suggest-programs", "--no-cache", ".", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    block = tomllib.loads(proc.stdout)["programs"]
    assert sorted(block.values()) == [
        ["post/passthrough.vert", "post/blur.frag"],
        ["post/passthrough.vert", "post/tonemap.frag"],
        ["terrain/ground.vert", "terrain/lit.frag"],  # the vertex stage's output is the fragment stages' input as well
        ["terrain/ground.vert", "terrain/patch.tesc", "terrain/surface.tese", "terrain/lit.frag"],
        ["terrain/ground.vert", "terrain/patch.tesc", "terrain/surface.tese", "terrain/wire.frag"],
        ["terrain/ground.vert", "terrain/wire.frag"],
    ], proc.stdout
    for alone in ("post/normals.frag", "post/weights.vert", "post/three.frag"):
        assert f"# {alone}: no stage's outputs match" in proc.stdout
    assert proc.stderr.strip().splitlines()[-1].startswith("check-shaders: 6 chain(s) proposed, linked only once they are in [programs]")
    (tmp_path / "check-shaders.toml").write_text(proc.stdout)  # pasted as it is
    after = check("--no-cache", ".", cwd=tmp_path)
    assert after.returncode == 0 and "6 program(s) linked" in after.stdout.splitlines()[-1], after.stdout


needs_slang = pytest.mark.skipif(
    not __import__("vkclouds.shadercheck.slang", fromlist=["available"]).available(), reason="the slang extra is not installed"
)

HLSL_VS = """struct VSOut { float4 pos : SV_POSITION; [[vk::location(0)]] float2 uv : TEXCOORD0; };
[[vk::binding(0, 0)]] cbuffer UBO { float4x4 mvp; };
VSOut main(float3 p : POSITION, float2 uv : TEXCOORD0) { VSOut o; o.pos = mul(mvp, float4(p, 1.0)); o.uv = uv; return o; }
"""
HLSL_PS = """Texture2D colorMap : register(t1);
SamplerState colorSampler : register(s1);
float4 main([[vk::location(0)]] float2 uv : TEXCOORD0) : SV_TARGET { return colorMap.Sample(colorSampler, uv) * SCALE; }
"""
SLANG_TWO = """import palette;
struct V { float4 pos : SV_Position; float2 uv; };
[shader("vertex")]
V vertexMain(uint id : SV_VertexID) { V v; v.uv = float2(id & 1, id >> 1); v.pos = float4(v.uv, 0.0, 1.0); return v; }
[shader("fragment")]
float4 fragmentMain(V v) : SV_Target { return float4(tint(v.uv), 1.0); }
"""


@needs_slang
def test_hlsl_and_slang_are_compiled_linked_and_built_like_glsl(tmp_path):
    """HLSL under GLSL stage suffixes (languages = {...} = "hlsl" in the config) with register()
    and [[vk::binding]], a texture and a sampler at one binding (one combined image sampler
    descriptor), and a Slang module with two entry points importing a module that has none: each
    is compiled with the Slang compiler, linked across its stages and built as a pipeline on the
    device; -D reaches it; an error is at its file and line, named by entry point."""
    hlsl = tmp_path / "hlsl"
    hlsl.mkdir()
    (hlsl / "textured.vert").write_text(HLSL_VS)
    (hlsl / "textured.frag").write_text(HLSL_PS)
    (tmp_path / "sky.slang").write_text(SLANG_TWO)
    (tmp_path / "palette.slang").write_text("module palette;\npublic float3 tint(float2 uv) { return float3(uv, 0.5); }\n")
    (tmp_path / "check-shaders.toml").write_text('defines = ["SCALE=2.0"]\n[languages]\n"hlsl/**" = "hlsl"\n')
    proc = cli("check-shaders", "--no-cache", "--format", "json", ".", cwd=tmp_path)
    report = json.loads(proc.stdout)
    assert proc.returncode == 0, proc.stdout
    assert report["programs_linked"] == 2 and report["pipelines_built"] == 2, report["summary"]
    assert "the Slang compiler for 3 HLSL/Slang file(s)" in report["summary"] and "skipped 1 include file(s)" in report["summary"]
    assert sorted((Path(f["path"]).name, f["stage"]) for f in report["files"]) == [
        ("sky.slang", "frag"),
        ("sky.slang", "vert"),
        ("textured.frag", "frag"),
        ("textured.vert", "vert"),
    ]
    (tmp_path / "sky.slang").write_text(SLANG_TWO.replace("tint(v.uv)", "tint(v.uv) * undefined_thing"))
    (tmp_path / "check-shaders.toml").write_text('[languages]\n"hlsl/**" = "hlsl"\n')  # no SCALE: the HLSL fails where it is used
    proc = cli("check-shaders", "--no-cache", ".", cwd=tmp_path)
    assert proc.returncode == 1
    errors = [ln for ln in proc.stdout.splitlines() if ": error: " in ln]
    assert any(ln.startswith("sky.slang:6:") and "[fragmentMain]" in ln and "undefined_thing" in ln for ln in errors), errors
    assert any(ln.startswith("hlsl/textured.frag:3:") and "SCALE" in ln for ln in errors), errors
    proc = cli("check-shaders", "--no-cache", "-D", "SCALE=1.0", "hlsl", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout
    # the cache: an imported module is part of the key (a change to it checks the importer again)
    (tmp_path / "sky.slang").write_text(SLANG_TWO)
    assert cli("check-shaders", "--no-device", "sky.slang", cwd=tmp_path).returncode == 0
    warm = cli("check-shaders", "--no-device", "sky.slang", cwd=tmp_path)
    assert "2 from the cache" in warm.stdout.splitlines()[-1], warm.stdout
    (tmp_path / "palette.slang").write_text("module palette;\npublic float3 tint(float2 uv) { return float3(uv, gone); }\n")
    cold = cli("check-shaders", "--no-device", "sky.slang", cwd=tmp_path)
    assert cold.returncode == 1 and "from the cache" not in cold.stdout.splitlines()[-1], cold.stdout
    assert any(ln.startswith("palette.slang:2:") and "gone" in ln for ln in cold.stdout.splitlines()), cold.stdout


@needs_slang
def test_a_slang_compiler_crash_is_one_error_and_the_run_goes_on(tmp_path, monkeypatch):
    """The compiler runs in a child process: where it crashes on a file, that file gets one error
    naming the crash, the others are checked, and the crash is not cached."""
    for name, blue in (("a", "0.0"), ("b", "1.0")):  # (two texts: identical files would share one cache entry)
        (tmp_path / f"{name}.slang").write_text(SLANG_TWO.replace("import palette;\n", "").replace("tint(v.uv)", f"float3(v.uv, {blue})"))
    monkeypatch.setenv("VKCLOUDS_SLANG_CRASH_ON", "a.slang")
    proc = cli("check-shaders", "--no-device", ".", cwd=tmp_path)
    assert proc.returncode == 1
    errors = [ln for ln in proc.stdout.splitlines() if ": error: " in ln]
    assert len(errors) == 2 and all(ln.startswith("a.slang:1: error: [") and "the Slang compiler crashed (SIGSEGV)" in ln for ln in errors), errors
    assert "FAIL, 2 of 4 shader variant(s) of 2 file(s)" in proc.stdout.splitlines()[-1]
    again = cli("check-shaders", "--no-device", ".", cwd=tmp_path)
    assert "2 from the cache" in again.stdout.splitlines()[-1], again.stdout  # b's two entry points; a's crash is not kept


def test_hlsl_and_slang_without_the_extra_are_one_note(tmp_path, monkeypatch):
    """Without slangpy, .hlsl and .slang files are one note in the summary naming the extra; the
    GLSL beside them is checked, and nothing crashes."""
    from vkclouds.shadercheck import check as check_module

    monkeypatch.setattr(check_module, "slang_available", lambda: False)
    (tmp_path / "ok.frag").write_text(shader("frag")[0])
    (tmp_path / "sky.slang").write_text(SLANG_TWO)
    (tmp_path / "post_ps.hlsl").write_text(HLSL_PS)
    proc = check("--no-cache", ".", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout
    summary = proc.stdout.splitlines()[-1]
    assert summary.startswith("check-shaders: OK, all 1 shader(s)"), summary
    assert (
        "2 HLSL/Slang file(s) not checked: HLSL and Slang need the Slang compiler, from slangpy, which is not installed: pip install 'vkclouds[slang]'"
        in summary
    )


@needs_slang
def test_the_slang_compiler_processes_are_capped_whatever_j_says(tmp_path, monkeypatch):
    """Each compiler process holds some 200 MB: -j 8 on many files starts MAX_CHILDREN of them at
    most, and every file is checked."""
    from vkclouds.shadercheck import slang

    monkeypatch.setattr(slang, "MAX_CHILDREN", 2)
    monkeypatch.setattr(slang, "_all", set())
    monkeypatch.setattr(slang, "_idle", [])
    for i in range(8):
        (tmp_path / f"s{i}.slang").write_text(SLANG_TWO.replace("import palette;\n", "").replace("tint(v.uv)", f"float3(v.uv, {i}.0)"))
    proc = cli("check-shaders", "--no-device", "--no-cache", "-j", "8", ".", cwd=tmp_path)
    assert proc.returncode == 0 and "all 16 shader variant(s) of 8 file(s)" in proc.stdout, proc.stdout
    assert 1 <= len(slang._all) <= 2
