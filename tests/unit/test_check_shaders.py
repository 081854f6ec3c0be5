"""`vkclouds check-shaders` for real shader trees (vkclouds/shadercheck/check.py, vkclouds/shadercheck/report.py):
every stage, linked stage interfaces, variants from a config file, the cache, the CI formats,
closed pipes and include cycles. Most runs skip the device (--no-device) to stay fast; the
device checks have their own tests in tests/cli/test_shader_tools.py."""

from __future__ import annotations

from pathlib import Path


def test_ray_tracing_programs_are_the_folders_ray_tracing_shaders(tmp_path):
    from vkclouds.shadercheck.check import Job, ray_tracing_groups

    rt, hits_only = tmp_path / "rt", tmp_path / "hits"
    rt.mkdir()
    hits_only.mkdir()
    names = ["shadow.rmiss", "closesthit.rchit", "miss.rmiss", "raygen.rgen", "sphere.rint", "sphere.rchit", "call.rcall"]
    jobs = [Job(rt / n, n.split(".")[1], (), [], []) for n in names]
    jobs += [Job(hits_only / "lonely.rchit", "rchit", (), [], [])]
    jobs += [Job(rt / v, "vert", (), [], []) for v in ("x.vert",)]
    groups = ray_tracing_groups(jobs)
    assert len(groups) == 1  # the folder without a ray-generation shader makes none
    assert [j.path.name for j in groups[0]] == [
        "raygen.rgen",
        "sphere.rint",
        "closesthit.rchit",
        "sphere.rchit",
        "miss.rmiss",
        "shadow.rmiss",
        "call.rcall",
    ]


def test_github_annotations_are_capped_per_file():
    """GitHub shows a limited number of annotations a step: a file gets at most 10, errors first,
    and one more saying how many it has beyond them; another file keeps its own."""
    from types import SimpleNamespace

    from vkclouds.shadercheck.report import GITHUB_PER_FILE, github
    from vkclouds.shadercheck.tools import Diagnostic

    many = [Diagnostic("a.frag", i + 1, "warning" if i < 5 else "error", f"problem {i}", "compile") for i in range(15)]
    other = [Diagnostic("b.vert", 3, "error", "the other file's", "compile")]
    lines = github(SimpleNamespace(diagnostics=many + other)).splitlines()
    mine = [ln for ln in lines if "file=a.frag" in ln]
    assert len(mine) == GITHUB_PER_FILE + 1 and all(ln.startswith("::error") for ln in mine[:10])
    assert "5 more diagnostic(s) (0 error(s)) in this file" in mine[-1] and mine[-1].startswith("::warning")
    assert [ln for ln in lines if "file=b.vert" in ln] == ["::error file=b.vert,line=3,title=check-shaders compile::the other file's"]


def test_layer_messages_carry_no_handles():
    from vkclouds.gpu.check import without_handles

    raw = (
        "[ VUID-x ] Object 0: handle = 0x70000000007, type = VK_OBJECT_TYPE_SHADER_MODULE; | MessageID = 0x609a13b | "
        "member:13 offset:4 is out of range in VkPipelineLayout 0x55aa3c0d1e20"
    )
    text = without_handles(raw)
    assert "0x70000000007" not in text and "0x55aa3c0d1e20" not in text
    assert "VK_OBJECT_TYPE_SHADER_MODULE;" in text and text.endswith("in VkPipelineLayout") and "MessageID = 0x609a13b" in text


def test_push_constant_block_sizes_from_reflection():
    from vkclouds.gpu.shaders import load_spirv
    from vkclouds.scene.contracts import CULL_PUSH, NOISE_PUSH
    from vkclouds.spirv_reflect import push_constant_block

    assert push_constant_block(load_spirv("cull.comp")) == ("Push", CULL_PUSH.dtype.itemsize)
    assert push_constant_block(load_spirv("noise.comp")) == ("Params", NOISE_PUSH.dtype.itemsize)
    assert push_constant_block(load_spirv("clouds.frag")) is None


def test_the_capability_table_names_real_features():
    """Every feature the table names is a member of a Vulkan feature struct (a typo would make
    a shader 'not checked' on every device)."""
    import vulkan as vk

    from vkclouds.shadercheck.needs import CAPABILITIES

    members = set()
    for struct_name in (
        "VkPhysicalDeviceFeatures",
        "VkPhysicalDeviceVulkan11Features",
        "VkPhysicalDeviceVulkan12Features",
        "VkPhysicalDeviceVulkan13Features",
        "VkPhysicalDeviceRayQueryFeaturesKHR",
        "VkPhysicalDeviceRayTracingPipelineFeaturesKHR",
        "VkPhysicalDeviceMeshShaderFeaturesEXT",
        "VkPhysicalDeviceFragmentShaderBarycentricFeaturesKHR",
        "VkPhysicalDeviceFragmentShadingRateFeaturesKHR",
        "VkPhysicalDeviceShaderClockFeaturesKHR",
        "VkPhysicalDeviceFragmentShaderInterlockFeaturesEXT",
    ):
        members |= {f for f, _ in vk.ffi.typeof(struct_name).fields}
    for cap, (name, allow, _) in CAPABILITIES.items():
        assert all(f in members for f in allow), (cap, name, allow)


def test_a_pipeline_message_is_blamed_on_the_stage_it_names():
    from types import SimpleNamespace

    from vkclouds.shadercheck.check import blamed_stage

    vert, frag = SimpleNamespace(stage="vert"), SimpleNamespace(stage="frag")
    assert blamed_stage("Shader Stage VK_SHADER_STAGE_FRAGMENT_BIT exceeds component limit", [vert, frag]) is frag
    assert blamed_stage("vkCreateGraphicsPipelines(): pCreateInfos[0].pStages[1] is invalid", [vert, frag]) is frag
    assert blamed_stage("pStages[0].module uses an unsupported capability", [vert, frag]) is vert
    assert blamed_stage("the render pass has no attachment 1", [vert, frag]) is None


def test_glslang_columns_are_kept_where_it_gives_them(tmp_path):
    from vkclouds.shadercheck.tools import _parse_glslang

    src = tmp_path / "a.frag"
    log = f"ERROR: {src}:7:13: 'nope' : undeclared identifier\nERROR: {src}:8: 'x' : no column here\n"
    d = _parse_glslang(log, src)
    assert [(x.line, x.column) for x in d] == [(7, 13), (8, 0)] and str(d[0]).startswith(f"{src}:7:13: error:")


VS_UV = "#version 450\nlayout(location = 0) out vec2 uv;\nvoid main() { uv = vec2(0.0); gl_Position = vec4(0.0); }\n"
FS_UV = "#version 450\nlayout(location = 0) in vec2 uv;\nlayout(location = 0) out vec4 c;\nvoid main() { c = vec4(uv, 0.0, 1.0); }\n"


def test_stems_that_differ_by_a_stage_word_are_one_program(tmp_path):
    """vert_shader.vert and frag_shader.frag, foo_vs.vert and foo_ps.frag, foo.vs and foo.fs (short
    suffixes, on files with a #version line: an F# lib.fs is no shader) are programs; where taking
    the word out would give two files of one stage the same stem, each keeps its own."""
    from vkclouds.shadercheck.check import discover, list_programs

    tree = {
        "rt/vert_shader.vert": VS_UV,
        "rt/frag_shader.frag": FS_UV,
        "rt/passthrough.vert": VS_UV,
        "rt/post.frag": FS_UV,
        "hlslish/foo_vs.vert": VS_UV,
        "hlslish/foo_ps.frag": FS_UV,
        "short/foo.vs": VS_UV,
        "short/foo.fs.glsl": FS_UV,
        "short/lib.fs": "let x = 1\n",
        "both/foo.vert": VS_UV,
        "both/foo_vs.vert": VS_UV,
        "both/foo.frag": FS_UV,
    }
    for name, text in tree.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    found = discover([tmp_path])
    assert {p.name: st for p, st in found.shaders}["foo.vs"] == "vert" and {p.name: st for p, st in found.shaders}["foo.fs.glsl"] == "frag"
    assert [p.name for p in found.other] == ["lib.fs"]
    programs = {tuple(Path(f).relative_to(tmp_path).as_posix() for f in files) for files in list_programs([tmp_path])}
    assert programs == {
        ("rt/vert_shader.vert", "rt/frag_shader.frag"),
        ("rt/passthrough.vert", "rt/post.frag"),  # the folder's lone chain, once the stage words pair the others
        ("hlslish/foo_vs.vert", "hlslish/foo_ps.frag"),
        ("short/foo.vs", "short/foo.fs.glsl"),
        ("both/foo.vert", "both/foo.frag"),
    }
