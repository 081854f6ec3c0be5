"""Driver-side shader checks for `vkclouds check-shaders`: create the shader module (and, for
compute, a pipeline with a layout reflected from the SPIR-V) with validation on, because a
driver can reject SPIR-V that glslang and spirv-val accepted."""

from __future__ import annotations

import contextlib
import re

from vkclouds.errors import VkcloudsError
from vkclouds.gpu._vk import GpuObject, ffi, vk, vk_error_name
from vkclouds.spirv_reflect import (
    MODE_INPUT_LINES,
    MODE_INPUT_LINES_ADJ,
    MODE_INPUT_POINTS,
    MODE_INPUT_TRIANGLES_ADJ,
    MODE_OUTPUT_VERTICES,
    execution_modes,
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
        problems.append(str(exc))
    finally:
        owner.close()
    problems += _validation_problems(ctx, before)


def driver_check(ctx, code: bytes, label: str) -> list[str]:
    """Problems the device or the validation layer reports for this module (empty = fine). What
    it makes is owned by one throw-away GpuObject and destroyed before it returns."""
    problems: list[str] = []
    with _checking(ctx, f"the driver check of {label}", problems, "the driver rejected it") as owner:
        (module,) = _modules(owner, [code])
        refl = reflect(code)
        if refl.stage == "comp":
            _compute_pipeline(owner, module, refl)
    return problems


def _validation_problems(ctx, before: int) -> list[str]:
    """The validation layer's messages since ``before``, one line each, taken off the context
    (reported per file, not as a context failure)."""
    out = []
    for level, msg in ctx.validation_messages[before:]:
        text = " ".join(msg.split()).split(" The Vulkan spec states:")[0]
        out.append(f"validation {level}: {text}")
    del ctx.validation_messages[before:]
    return out


def _reflected_layout(owner, sets: dict, push_stages: int):
    """A pipeline layout from reflected bindings, ``sets[set][binding] = [kind, count, stage
    flags]`` (a set with no bindings stays empty), with a push-constant range of the device's
    largest size for ``push_stages`` (0: none)."""
    ctx, dev = owner.ctx, owner.ctx.device
    layouts = []
    for s in range(max(sets) + 1 if sets else 0):
        binds = [
            vk.VkDescriptorSetLayoutBinding(binding=b, descriptorType=getattr(vk, f"VK_DESCRIPTOR_TYPE_{kind}"), descriptorCount=n, stageFlags=flags)
            for b, (kind, n, flags) in sorted(sets.get(s, {}).items())
        ]
        linfo = vk.VkDescriptorSetLayoutCreateInfo(bindingCount=len(binds), pBindings=binds or None)
        layouts.append(
            owner.own(
                "VkDescriptorSetLayout", vk.vkCreateDescriptorSetLayout(dev, linfo, None), lambda h: vk.vkDestroyDescriptorSetLayout(dev, h, None)
            )
        )
    ranges = [vk.VkPushConstantRange(stageFlags=push_stages, offset=0, size=ctx.limits.maxPushConstantsSize)] if push_stages else []
    pinfo = vk.VkPipelineLayoutCreateInfo(
        setLayoutCount=len(layouts), pSetLayouts=layouts or None, pushConstantRangeCount=len(ranges), pPushConstantRanges=ranges or None
    )
    return owner.own("VkPipelineLayout", vk.vkCreatePipelineLayout(dev, pinfo, None), lambda h: vk.vkDestroyPipelineLayout(dev, h, None))


def _add_bindings(sets: dict, refl, stage_bit: int) -> None:
    """Merge one module's reflected bindings into ``sets`` (for _reflected_layout)."""
    for set_, b, kind, n in refl.bindings:
        sets.setdefault(set_, {}).setdefault(b, [kind, n, 0])[2] |= stage_bit


def _compute_pipeline(owner, module, refl) -> None:
    dev = owner.ctx.device
    sets: dict[int, dict] = {}
    _add_bindings(sets, refl, vk.VK_SHADER_STAGE_COMPUTE_BIT)
    pl = _reflected_layout(owner, sets, vk.VK_SHADER_STAGE_COMPUTE_BIT if refl.push_constants else 0)
    entry = ffi.new("char[]", b"main")
    stage = vk.VkPipelineShaderStageCreateInfo(stage=vk.VK_SHADER_STAGE_COMPUTE_BIT, module=module, pName=entry)
    cinfo = vk.VkComputePipelineCreateInfo(stage=stage, layout=pl)
    owner.own("VkPipeline", vk.vkCreateComputePipelines(dev, None, 1, [cinfo], None)[0], lambda h: vk.vkDestroyPipeline(dev, h, None))


_STAGE_BITS = {
    "vert": "VERTEX",
    "tesc": "TESSELLATION_CONTROL",
    "tese": "TESSELLATION_EVALUATION",
    "geom": "GEOMETRY",
    "frag": "FRAGMENT",
    "task": "TASK_BIT_EXT",
    "mesh": "MESH_BIT_EXT",
    "rgen": "RAYGEN_BIT_KHR",
    "rmiss": "MISS_BIT_KHR",
    "rcall": "CALLABLE_BIT_KHR",
    "rchit": "CLOSEST_HIT_BIT_KHR",
    "rahit": "ANY_HIT_BIT_KHR",
    "rint": "INTERSECTION_BIT_KHR",
}
GRAPHICS_ORDER = ("task", "mesh", "vert", "tesc", "tese", "geom", "frag")


def stage_bit(stage: str) -> int:
    name = _STAGE_BITS[stage]
    return getattr(vk, f"VK_SHADER_STAGE_{name}" if name.endswith(("_EXT", "_KHR")) else f"VK_SHADER_STAGE_{name}_BIT")


def _modules(owner, codes: list[bytes]) -> list:
    dev = owner.ctx.device
    return [
        owner.own(
            "VkShaderModule",
            vk.vkCreateShaderModule(dev, vk.VkShaderModuleCreateInfo(codeSize=len(c), pCode=c), None),
            lambda h: vk.vkDestroyShaderModule(dev, h, None),
        )
        for c in codes
    ]


def _layout_of(owner, staged: list[tuple[str, bytes]]):
    """A pipeline layout reflected from every (stage, SPIR-V) of one pipeline."""
    sets: dict[int, dict[int, list]] = {}
    push = 0
    for st, code in staged:
        refl = reflect(code)
        _add_bindings(sets, refl, stage_bit(st))
        if refl.push_constants:
            push |= stage_bit(st)
    return _reflected_layout(owner, sets, push)


_BASE_FORMAT = {"float": "SFLOAT", "int": "SINT", "uint": "UINT"}
_CHANNELS = ("R32", "R32G32", "R32G32B32", "R32G32B32A32")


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
    frag) become one graphics pipeline: a layout reflected from all stages, vertex inputs from
    the vertex shader's, a render pass with a colour attachment per fragment output. Everything
    made is destroyed before it returns."""
    problems: list[str] = []
    dev = ctx.device
    with _checking(ctx, f"the pipeline check of {label}", problems, "the driver rejected the pipeline") as owner:
        order = [s for s in GRAPHICS_ORDER if s in modules]
        entry = ffi.new("char[]", b"main")
        stage_infos = [
            vk.VkPipelineShaderStageCreateInfo(stage=stage_bit(s), module=m, pName=entry)
            for s, m in zip(order, _modules(owner, [modules[s] for s in order]), strict=True)
        ]
        layout = _layout_of(owner, [(s, modules[s]) for s in order])
        mesh = "mesh" in modules
        # the render pass: a colour attachment at each fragment output's location
        outs = interface(modules["frag"])[2] if "frag" in modules else []
        count = max((v.location for v in outs), default=-1) + 1
        by_loc = {v.location: v for v in outs}
        attachments, refs = [], []
        for loc in range(count):
            if loc not in by_loc:
                refs.append(vk.VkAttachmentReference(attachment=vk.VK_ATTACHMENT_UNUSED, layout=vk.VK_IMAGE_LAYOUT_UNDEFINED))
                continue
            refs.append(vk.VkAttachmentReference(attachment=len(attachments), layout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL))
            attachments.append(
                vk.VkAttachmentDescription(
                    format=getattr(vk, _format(by_loc[loc].type)),
                    samples=vk.VK_SAMPLE_COUNT_1_BIT,
                    loadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
                    storeOp=vk.VK_ATTACHMENT_STORE_OP_STORE,
                    stencilLoadOp=vk.VK_ATTACHMENT_LOAD_OP_DONT_CARE,
                    stencilStoreOp=vk.VK_ATTACHMENT_STORE_OP_DONT_CARE,
                    initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
                    finalLayout=vk.VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                )
            )
        subpass = vk.VkSubpassDescription(
            pipelineBindPoint=vk.VK_PIPELINE_BIND_POINT_GRAPHICS, colorAttachmentCount=len(refs), pColorAttachments=refs or None
        )
        rinfo = vk.VkRenderPassCreateInfo(attachmentCount=len(attachments), pAttachments=attachments or None, subpassCount=1, pSubpasses=[subpass])
        render_pass = owner.own("VkRenderPass", vk.vkCreateRenderPass(dev, rinfo, None), lambda h: vk.vkDestroyRenderPass(dev, h, None))
        # vertex input: one binding, the vertex shader's inputs one after another
        attrs, offset = [], 0
        for v in sorted(interface(modules["vert"])[1] if not mesh else [], key=lambda v: (v.location, v.component)):
            attrs.append(vk.VkVertexInputAttributeDescription(location=v.location, binding=0, format=getattr(vk, _format(v.type)), offset=offset))
            offset += 16
        vbind = [vk.VkVertexInputBindingDescription(binding=0, stride=max(offset, 16), inputRate=vk.VK_VERTEX_INPUT_RATE_VERTEX)] if attrs else []
        vertex_input = vk.VkPipelineVertexInputStateCreateInfo(
            vertexBindingDescriptionCount=len(vbind),
            pVertexBindingDescriptions=vbind or None,
            vertexAttributeDescriptionCount=len(attrs),
            pVertexAttributeDescriptions=attrs or None,
        )
        tess = "tesc" in modules and "tese" in modules
        topology = vk.VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST
        if tess:
            topology = vk.VK_PRIMITIVE_TOPOLOGY_PATCH_LIST
        elif "geom" in modules:
            modes = execution_modes(modules["geom"])
            topology = next(
                (
                    t
                    for m, t in (
                        (MODE_INPUT_POINTS, vk.VK_PRIMITIVE_TOPOLOGY_POINT_LIST),
                        (MODE_INPUT_LINES, vk.VK_PRIMITIVE_TOPOLOGY_LINE_LIST),
                        (MODE_INPUT_LINES_ADJ, vk.VK_PRIMITIVE_TOPOLOGY_LINE_LIST_WITH_ADJACENCY),
                        (MODE_INPUT_TRIANGLES_ADJ, vk.VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST_WITH_ADJACENCY),
                    )
                    if m in modes
                ),
                topology,
            )
        control_points = execution_modes(modules["tesc"]).get(MODE_OUTPUT_VERTICES, [3])[0] if tess else 0
        input_assembly = vk.VkPipelineInputAssemblyStateCreateInfo(topology=topology)
        tess_state = vk.VkPipelineTessellationStateCreateInfo(patchControlPoints=max(1, control_points)) if tess else None
        viewport = vk.VkPipelineViewportStateCreateInfo(viewportCount=1, scissorCount=1)
        raster = vk.VkPipelineRasterizationStateCreateInfo(
            polygonMode=vk.VK_POLYGON_MODE_FILL, cullMode=vk.VK_CULL_MODE_NONE, frontFace=vk.VK_FRONT_FACE_COUNTER_CLOCKWISE, lineWidth=1.0
        )
        multisample = vk.VkPipelineMultisampleStateCreateInfo(rasterizationSamples=vk.VK_SAMPLE_COUNT_1_BIT)
        mask = vk.VK_COLOR_COMPONENT_R_BIT | vk.VK_COLOR_COMPONENT_G_BIT | vk.VK_COLOR_COMPONENT_B_BIT | vk.VK_COLOR_COMPONENT_A_BIT
        blends = [vk.VkPipelineColorBlendAttachmentState(colorWriteMask=mask) for _ in refs]
        blend = vk.VkPipelineColorBlendStateCreateInfo(attachmentCount=len(blends), pAttachments=blends or None)
        dyn_states = [vk.VK_DYNAMIC_STATE_VIEWPORT, vk.VK_DYNAMIC_STATE_SCISSOR]
        dynamic = vk.VkPipelineDynamicStateCreateInfo(dynamicStateCount=len(dyn_states), pDynamicStates=dyn_states)
        info = vk.VkGraphicsPipelineCreateInfo(
            stageCount=len(stage_infos),
            pStages=stage_infos,
            pVertexInputState=None if mesh else vertex_input,
            pInputAssemblyState=None if mesh else input_assembly,
            pTessellationState=tess_state,
            pViewportState=viewport,
            pRasterizationState=raster,
            pMultisampleState=multisample,
            pColorBlendState=blend,
            pDynamicState=dynamic,
            layout=layout,
            renderPass=render_pass,
            subpass=0,
        )
        # (the structs above, and what they point at, stay bound to locals until this call)
        owner.own("VkPipeline", vk.vkCreateGraphicsPipelines(dev, None, 1, [info], None)[0], lambda h: vk.vkDestroyPipeline(dev, h, None))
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
        layout = _layout_of(owner, [(st, code) for st, _, code in shaders])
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
