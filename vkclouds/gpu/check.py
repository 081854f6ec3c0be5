"""Driver-side shader checks for `vkclouds check-shaders`: create the shader module (and, for
compute, a pipeline with a layout reflected from the SPIR-V) with validation on, because a
driver can reject SPIR-V that glslang and spirv-val accepted."""

from __future__ import annotations

from vkclouds.errors import VkcloudsError
from vkclouds.gpu._vk import GpuObject, ffi, vk, vk_error_name
from vkclouds.spirv_reflect import reflect


def driver_check(ctx, code: bytes, label: str) -> list[str]:
    """Problems the device or the validation layer reports for this module (empty = fine). What
    it makes is owned by one throw-away GpuObject and destroyed before it returns."""
    before = len(ctx.validation_messages)
    problems: list[str] = []
    owner = GpuObject(ctx, f"the driver check of {label}")
    dev = ctx.device
    try:
        info = vk.VkShaderModuleCreateInfo(codeSize=len(code), pCode=code)
        module = owner.own("VkShaderModule", vk.vkCreateShaderModule(dev, info, None), lambda h: vk.vkDestroyShaderModule(dev, h, None))
        refl = reflect(code)
        if refl.stage == "comp":
            _compute_pipeline(owner, module, refl)
    except (vk.VkError, vk.VkException) as exc:
        problems.append(f"the driver rejected it: {vk_error_name(exc)}")
    except VkcloudsError as exc:
        problems.append(str(exc))
    finally:
        owner.close()
    for level, msg in ctx.validation_messages[before:]:
        text = " ".join(msg.split()).split(" The Vulkan spec states:")[0]
        problems.append(f"validation {level}: {text}")
    del ctx.validation_messages[before:]  # reported here, per file, not as a context failure
    return problems


def _compute_pipeline(owner, module, refl) -> None:
    ctx = owner.ctx
    dev = ctx.device
    sets: dict[int, list] = {}
    for s, b, kind, n in refl.bindings:
        sets.setdefault(s, []).append(
            vk.VkDescriptorSetLayoutBinding(
                binding=b, descriptorType=getattr(vk, f"VK_DESCRIPTOR_TYPE_{kind}"), descriptorCount=n,
                stageFlags=vk.VK_SHADER_STAGE_COMPUTE_BIT,
            )
        )
    layouts = []
    for s in range(max(sets) + 1 if sets else 0):
        binds = sets.get(s, [])
        linfo = vk.VkDescriptorSetLayoutCreateInfo(bindingCount=len(binds), pBindings=binds or None)
        layouts.append(owner.own("VkDescriptorSetLayout", vk.vkCreateDescriptorSetLayout(dev, linfo, None),
                                 lambda h: vk.vkDestroyDescriptorSetLayout(dev, h, None)))
    ranges = (
        [vk.VkPushConstantRange(stageFlags=vk.VK_SHADER_STAGE_COMPUTE_BIT, offset=0, size=ctx.limits.maxPushConstantsSize)]
        if refl.push_constants
        else []
    )
    pinfo = vk.VkPipelineLayoutCreateInfo(
        setLayoutCount=len(layouts), pSetLayouts=layouts or None, pushConstantRangeCount=len(ranges), pPushConstantRanges=ranges or None
    )
    pl = owner.own("VkPipelineLayout", vk.vkCreatePipelineLayout(dev, pinfo, None), lambda h: vk.vkDestroyPipelineLayout(dev, h, None))
    entry = ffi.new("char[]", b"main")
    stage = vk.VkPipelineShaderStageCreateInfo(stage=vk.VK_SHADER_STAGE_COMPUTE_BIT, module=module, pName=entry)
    cinfo = vk.VkComputePipelineCreateInfo(stage=stage, layout=pl)
    owner.own("VkPipeline", vk.vkCreateComputePipelines(dev, None, 1, [cinfo], None)[0], lambda h: vk.vkDestroyPipeline(dev, h, None))
