"""Driver-side shader checks for `vkclouds check-shaders`: create the shader module (and, for
compute, a pipeline with a layout reflected from the SPIR-V) with validation on, because a
driver can reject SPIR-V that glslang and spirv-val accepted. The modules, layouts and pipelines
are the renderer's own builders (gpu/shaders.py, gpu/pipelines.py, gpu/targets.py), with the
shapes a shader asks for; only the ray-tracing pipeline is made here."""

from __future__ import annotations

import contextlib
import re

from vkclouds.errors import VkcloudsError
from vkclouds.gpu._vk import GpuObject, ffi, vk, vk_error_name
from vkclouds.gpu.pipelines import GRAPHICS_STAGES, ComputePipeline, GraphicsPipeline, GraphicsState, ReflectedLayout, check_push_constants, stage_bit
from vkclouds.gpu.shaders import ShaderModule
from vkclouds.gpu.targets import color_render_pass
from vkclouds.spirv_reflect import (
    MODE_INPUT_LINES,
    MODE_INPUT_LINES_ADJ,
    MODE_INPUT_POINTS,
    MODE_INPUT_TRIANGLES_ADJ,
    MODE_OUTPUT_VERTICES,
    execution_modes,
    input_attachments,
    interface,
    reflect,
)


@contextlib.contextmanager
def _checking(ctx, label: str, problems: list[str], rejected: str):
    """What a check makes is owned by one throw-away GpuObject, destroyed when the block ends; a
    Vulkan error becomes ``rejected: ERROR`` in ``problems``, a VkcloudsError its message, and the
    validation layer's messages of the block follow."""
    before = len(ctx.validation_messages)
    owner = GpuObject(ctx, label)
    try:
        yield owner
    except (vk.VkError, vk.VkException) as exc:
        problems.append(f"{rejected}: {vk_error_name(exc)}")
    except VkcloudsError as exc:
        cause = exc.__cause__
        problems.append(f"{rejected}: {vk_error_name(cause)}" if isinstance(cause, vk.VkError | vk.VkException) else str(exc))
    finally:
        owner.close()
    problems += _validation_problems(ctx, before)


def driver_check(ctx, code: bytes, label: str) -> list[str]:
    """Problems the device or the validation layer reports for this module (empty = fine): the
    shader module, and for compute a pipeline with a layout reflected from it (gpu/pipelines.py).
    What it makes is owned by one throw-away GpuObject and destroyed before it returns."""
    problems: list[str] = []
    with _checking(ctx, f"the driver check of {label}", problems, "the driver rejected it") as owner:
        owner.keep(ShaderModule(ctx, code, label))
        r = reflect(code)
        if r.push_constants:  # a stage alone too, not only in a program's layout
            check_push_constants(ctx, r.stage or "shader", code)
        if r.stage == "comp":
            layout = owner.keep(ReflectedLayout(ctx, [("comp", code)], label))
            owner.keep(ComputePipeline(ctx, code, layout=layout, label=label))
    return problems


_OBJECT = re.compile(r"Object \d+: handle = 0x[0-9a-fA-F]+, (?:name = [^;]*?, )?type = (VK_OBJECT_TYPE_\w+);")
_HANDLE = re.compile(r"\b(Vk[A-Z]\w+) 0x[0-9a-fA-F]+\b")


def without_handles(text: str) -> str:
    """A layer message without the handles and pointers that change every run (the object's type
    stays): the same problem reads the same each time, and a cached one stays true."""
    return _HANDLE.sub(r"\1", _OBJECT.sub(r"\1;", text))


def _validation_problems(ctx, before: int) -> list[str]:
    """The validation layer's messages since ``before``, one line each, taken off the context
    (reported per file, not as a context failure)."""
    out = []
    for level, msg in ctx.validation_messages[before:]:
        text = " ".join(msg.split()).split(" The Vulkan spec states:")[0]
        out.append(f"validation {level}: {without_handles(text)}")
    del ctx.validation_messages[before:]
    return out


def _modules(owner, codes: list[bytes]) -> list:
    return [owner.keep(ShaderModule(owner.ctx, c, owner.label)).handle for c in codes]


_BASE_FORMAT = {"float": "SFLOAT", "int": "SINT", "uint": "UINT"}
_CHANNELS = ("R32", "R32G32", "R32G32B32", "R32G32B32A32")


def _locations(v) -> list[tuple[int, str]]:
    """(location, element type) of each location an interface variable takes."""
    m = re.fullmatch(r"(.+)\[(\d+)\]", v.type)
    if m:
        return [(v.location + i, m.group(1)) for i in range(int(m.group(2)))]
    return [(v.location, v.type)]


def _format(type_name: str, default: str = "VK_FORMAT_R32G32B32A32_SFLOAT") -> str:
    """A 32-bit format for an interface type: float/vecN, int/ivecN, uint/uvecN."""
    m = re.fullmatch(r"(i|u)?vec([234])|(float|int|uint)", type_name)
    if not m:
        return default
    if m.group(3):
        return f"VK_FORMAT_R32_{_BASE_FORMAT[m.group(3)]}"
    base = {"i": "SINT", "u": "UINT", None: "SFLOAT"}[m.group(1)]
    return f"VK_FORMAT_{_CHANNELS[int(m.group(2)) - 1]}_{base}"


def program_check(ctx, modules: dict[str, bytes], label: str) -> list[str]:
    """Problems the device or the validation layer reports when ``modules`` (stage -> SPIR-V of
    one program: vert, optional tesc + tese and geom, frag; or optional task, mesh, optional
    frag) become one graphics pipeline (gpu/pipelines.py): a layout reflected from all stages,
    vertex inputs from the vertex shader's, a render pass with a colour attachment at each
    fragment output's location (gpu/targets.py). Everything made is destroyed before it returns."""
    problems: list[str] = []
    with _checking(ctx, f"the pipeline check of {label}", problems, "the driver rejected the pipeline") as owner:
        order = [s for s in GRAPHICS_STAGES if s in modules]
        layout = owner.keep(ReflectedLayout(ctx, [(s, modules[s]) for s in order], label))
        mesh = "mesh" in modules
        # the render pass: a colour attachment at each fragment output's location
        # (an array of outputs takes one location an element: out vec4 gbuffer[2] is two attachments)
        by_loc = dict(slot for v in (interface(modules["frag"])[2] if "frag" in modules else []) for slot in _locations(v))
        count = max(by_loc, default=-1) + 1
        # and an input attachment at each subpassInput's index, of its element type
        ins = input_attachments(modules["frag"]) if "frag" in modules else {}
        inputs = [_format({"float": "vec4", "int": "ivec4", "uint": "uvec4"}[ins[i]]) if i in ins else None for i in range(max(ins, default=-1) + 1)]
        render_pass = color_render_pass(owner, [_format(by_loc[loc]) if loc in by_loc else None for loc in range(count)], inputs)
        # vertex input: one binding, the vertex shader's inputs one after another
        attrs, offset = [], 0
        for v in sorted(interface(modules["vert"])[1] if not mesh else [], key=lambda v: (v.location, v.component)):
            attrs.append((v.location, 0, _format(v.type), offset))
            offset += 16
        tess = "tesc" in modules and "tese" in modules
        topology = "VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST"
        if not tess and "geom" in modules:
            modes = execution_modes(modules["geom"])
            topology = next(
                (
                    t
                    for m, t in (
                        (MODE_INPUT_POINTS, "VK_PRIMITIVE_TOPOLOGY_POINT_LIST"),
                        (MODE_INPUT_LINES, "VK_PRIMITIVE_TOPOLOGY_LINE_LIST"),
                        (MODE_INPUT_LINES_ADJ, "VK_PRIMITIVE_TOPOLOGY_LINE_LIST_WITH_ADJACENCY"),
                        (MODE_INPUT_TRIANGLES_ADJ, "VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST_WITH_ADJACENCY"),
                    )
                    if m in modes
                ),
                topology,
            )
        control_points = execution_modes(modules["tesc"]).get(MODE_OUTPUT_VERTICES, [3])[0] if tess else 0
        state = GraphicsState(
            topology=topology,
            patch_control_points=max(1, control_points) if tess else 0,
            vertex_bindings=((0, max(offset, 16)),) if attrs else (),
            vertex_attributes=tuple(attrs),
            color_attachments=count,
            depth_stencil=False,
        )
        owner.keep(GraphicsPipeline(ctx, {s: modules[s] for s in order}, render_pass, state, layout=layout, label=f"the pipeline {label}"))
    return problems


HIT_STAGES = ("rchit", "rahit", "rint")
# The bindings' VK_STRUCTURE_TYPE_RAY_TRACING_{PIPELINE,SHADER_GROUP}_CREATE_INFO_KHR are wrong
# (1000347015/16, counted from VK_KHR_ray_tracing_pipeline's number); the registry has them
# under VK_KHR_acceleration_structure's: 1000150015 and 1000150016.
RT_PIPELINE_CREATE_INFO = 1000150015
RT_SHADER_GROUP_CREATE_INFO = 1000150016


def ray_tracing_check(ctx, shaders: list[tuple[str, str, bytes]], label: str) -> list[str]:
    """Problems the device or the validation layer reports when ``shaders`` ((stage, group name,
    SPIR-V), at least one rgen) become one ray-tracing pipeline: each rgen, rmiss and rcall a
    general group, the rchit/rahit/rint shaders of one group name one hit group (procedural when
    it has an rint), a layout reflected from all of them, a recursion depth of 1. Needs a
    context with VK_KHR_ray_tracing_pipeline enabled."""
    problems: list[str] = []
    dev = ctx.device
    with _checking(ctx, f"the ray-tracing pipeline check of {label}", problems, "the driver rejected the pipeline") as owner:
        entry = ffi.new("char[]", b"main")
        mods = _modules(owner, [code for _, _, code in shaders])
        stages = [vk.VkPipelineShaderStageCreateInfo(stage=stage_bit(st), module=m, pName=entry) for (st, _, _), m in zip(shaders, mods, strict=True)]
        unused = vk.VK_SHADER_UNUSED_KHR
        groups, hits = [], {}
        for i, (st, name, _) in enumerate(shaders):
            if st in HIT_STAGES:
                hits.setdefault(name, {})[st] = i
            else:
                groups.append(
                    vk.VkRayTracingShaderGroupCreateInfoKHR(
                        sType=RT_SHADER_GROUP_CREATE_INFO,
                        type=vk.VK_RAY_TRACING_SHADER_GROUP_TYPE_GENERAL_KHR,
                        generalShader=i,
                        closestHitShader=unused,
                        anyHitShader=unused,
                        intersectionShader=unused,
                    )
                )
        for found in hits.values():
            kind = "PROCEDURAL" if "rint" in found else "TRIANGLES"
            groups.append(
                vk.VkRayTracingShaderGroupCreateInfoKHR(
                    sType=RT_SHADER_GROUP_CREATE_INFO,
                    type=getattr(vk, f"VK_RAY_TRACING_SHADER_GROUP_TYPE_{kind}_HIT_GROUP_KHR"),
                    generalShader=unused,
                    closestHitShader=found.get("rchit", unused),
                    anyHitShader=found.get("rahit", unused),
                    intersectionShader=found.get("rint", unused),
                )
            )
        layout = owner.keep(ReflectedLayout(ctx, [(st, code) for st, _, code in shaders], label)).layout
        info = vk.VkRayTracingPipelineCreateInfoKHR(
            sType=RT_PIPELINE_CREATE_INFO,
            stageCount=len(stages),
            pStages=stages,
            groupCount=len(groups),
            pGroups=groups,
            maxPipelineRayRecursionDepth=1,
            layout=layout,
        )
        create = vk.vkGetDeviceProcAddr(dev, "vkCreateRayTracingPipelinesKHR")
        owner.own("VkPipeline", create(dev, None, None, 1, [info], None)[0], lambda h: vk.vkDestroyPipeline(dev, h, None))
    return problems
