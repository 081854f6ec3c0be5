"""What a SPIR-V module asks of the device: each capability and extension it declares mapped to
the device feature (or extension) that allows it, after the Vulkan specification's SPIR-V
environment appendix (its "capabilities table"). check-shaders enables every feature the
device has; a module that needs one the device lacks is "not checked on this device: needs X",
a note and never an error, whatever else is checked with it (the verdict is the module's own)."""

from __future__ import annotations

from vkclouds.spirv_reflect import capabilities

# capability -> (its name, the features any one of which allows it, the extension that brings them)
CAPABILITIES = {
    2: ("Geometry", ("geometryShader",), None),
    3: ("Tessellation", ("tessellationShader",), None),
    9: ("Float16", ("shaderFloat16",), None),
    10: ("Float64", ("shaderFloat64",), None),
    11: ("Int64", ("shaderInt64",), None),
    12: ("Int64Atomics", ("shaderBufferInt64Atomics", "shaderSharedInt64Atomics"), None),
    22: ("Int16", ("shaderInt16",), None),
    23: ("TessellationPointSize", ("shaderTessellationAndGeometryPointSize",), None),
    24: ("GeometryPointSize", ("shaderTessellationAndGeometryPointSize",), None),
    25: ("ImageGatherExtended", ("shaderImageGatherExtended",), None),
    27: ("StorageImageMultisample", ("shaderStorageImageMultisample",), None),
    32: ("ClipDistance", ("shaderClipDistance",), None),
    33: ("CullDistance", ("shaderCullDistance",), None),
    34: ("ImageCubeArray", ("imageCubeArray",), None),
    35: ("SampleRateShading", ("sampleRateShading",), None),
    39: ("Int8", ("shaderInt8",), None),
    41: ("SparseResidency", ("shaderResourceResidency",), None),
    42: ("MinLod", ("shaderResourceMinLod",), None),
    45: ("SampledCubeArray", ("imageCubeArray",), None),
    49: ("StorageImageExtendedFormats", ("shaderStorageImageExtendedFormats",), None),
    55: ("StorageImageReadWithoutFormat", ("shaderStorageImageReadWithoutFormat",), None),
    56: ("StorageImageWriteWithoutFormat", ("shaderStorageImageWriteWithoutFormat",), None),
    57: ("MultiViewport", ("multiViewport",), None),
    4422: (
        "FragmentShadingRateKHR",
        ("pipelineFragmentShadingRate", "primitiveFragmentShadingRate", "attachmentFragmentShadingRate"),
        "VK_KHR_fragment_shading_rate",
    ),
    4427: ("DrawParameters", ("shaderDrawParameters",), None),
    4433: ("StorageBuffer16BitAccess", ("storageBuffer16BitAccess",), None),
    4434: ("UniformAndStorageBuffer16BitAccess", ("uniformAndStorageBuffer16BitAccess",), None),
    4435: ("StoragePushConstant16", ("storagePushConstant16",), None),
    4436: ("StorageInputOutput16", ("storageInputOutput16",), None),
    4439: ("MultiView", ("multiview",), None),
    4448: ("StorageBuffer8BitAccess", ("storageBuffer8BitAccess",), None),
    4449: ("UniformAndStorageBuffer8BitAccess", ("uniformAndStorageBuffer8BitAccess",), None),
    4450: ("StoragePushConstant8", ("storagePushConstant8",), None),
    4472: ("RayQueryKHR", ("rayQuery",), "VK_KHR_ray_query"),
    4478: ("RayTraversalPrimitiveCullingKHR", ("rayTraversalPrimitiveCulling",), "VK_KHR_ray_tracing_pipeline"),
    4479: ("RayTracingKHR", ("rayTracingPipeline",), "VK_KHR_ray_tracing_pipeline"),
    5055: ("ShaderClockKHR", ("shaderSubgroupClock", "shaderDeviceClock"), "VK_KHR_shader_clock"),
    5254: ("ShaderViewportIndexLayerEXT", ("shaderOutputViewportIndex", "shaderOutputLayer"), None),
    5283: ("MeshShadingEXT", ("meshShader",), "VK_EXT_mesh_shader"),
    5284: ("FragmentBarycentricKHR", ("fragmentShaderBarycentric",), "VK_KHR_fragment_shader_barycentric"),
    5302: ("RuntimeDescriptorArray", ("runtimeDescriptorArray",), None),
    5303: ("InputAttachmentArrayDynamicIndexing", ("shaderInputAttachmentArrayDynamicIndexing",), None),
    5304: ("UniformTexelBufferArrayDynamicIndexing", ("shaderUniformTexelBufferArrayDynamicIndexing",), None),
    5305: ("StorageTexelBufferArrayDynamicIndexing", ("shaderStorageTexelBufferArrayDynamicIndexing",), None),
    5306: ("UniformBufferArrayNonUniformIndexing", ("shaderUniformBufferArrayNonUniformIndexing",), None),
    5307: ("SampledImageArrayNonUniformIndexing", ("shaderSampledImageArrayNonUniformIndexing",), None),
    5308: ("StorageBufferArrayNonUniformIndexing", ("shaderStorageBufferArrayNonUniformIndexing",), None),
    5309: ("StorageImageArrayNonUniformIndexing", ("shaderStorageImageArrayNonUniformIndexing",), None),
    5310: ("InputAttachmentArrayNonUniformIndexing", ("shaderInputAttachmentArrayNonUniformIndexing",), None),
    5311: ("UniformTexelBufferArrayNonUniformIndexing", ("shaderUniformTexelBufferArrayNonUniformIndexing",), None),
    5312: ("StorageTexelBufferArrayNonUniformIndexing", ("shaderStorageTexelBufferArrayNonUniformIndexing",), None),
    5345: ("VulkanMemoryModel", ("vulkanMemoryModel",), None),
    5346: ("VulkanMemoryModelDeviceScope", ("vulkanMemoryModelDeviceScope",), None),
    5347: ("PhysicalStorageBufferAddresses", ("bufferDeviceAddress",), None),
    5363: ("FragmentShaderSampleInterlockEXT", ("fragmentShaderSampleInterlock",), "VK_EXT_fragment_shader_interlock"),
    5372: ("FragmentShaderPixelInterlockEXT", ("fragmentShaderPixelInterlock",), "VK_EXT_fragment_shader_interlock"),
    5379: ("DemoteToHelperInvocation", ("shaderDemoteToHelperInvocation",), None),
}
# SPIR-V extensions that need a device extension of their own (the rest come with a capability
# above, or are core): extension -> (the device extension, the Vulkan version that made it core)
EXTENSIONS = {
    "SPV_KHR_non_semantic_info": ("VK_KHR_shader_non_semantic_info", (1, 3)),
}
# GLSL extensions (OpSourceExtension) whose SPIR-V declares nothing of its own but needs a feature
SOURCE_EXTENSIONS = {
    "GL_EXT_scalar_block_layout": ("scalarBlockLayout",),
}


def unmet(code: bytes, features, extensions, api_version: tuple) -> list[str]:
    """What the module asks for that the device does not give: each as the features that would
    allow it (and the extension that brings them), e.g. ``fragmentShaderBarycentric
    (VK_KHR_fragment_shader_barycentric)``; empty when the device has everything."""
    caps, exts = capabilities(code)
    out: list[str] = []
    for cap in dict.fromkeys(caps):
        if cap not in CAPABILITIES:
            continue
        name, allow, ext = CAPABILITIES[cap]
        if any(f in features for f in allow):
            continue
        what = " or ".join(allow) + (f" ({ext})" if ext else "") + f" for {name}"
        out.append(what)
    for e in dict.fromkeys(exts):
        if e in SOURCE_EXTENSIONS and not any(f in features for f in SOURCE_EXTENSIONS[e]):
            out.append(" or ".join(SOURCE_EXTENSIONS[e]) + f" for {e}")
        if e in EXTENSIONS:
            dev_ext, core = EXTENSIONS[e]
            if dev_ext not in extensions and tuple(api_version[:2]) < core:
                out.append(f"{dev_ext} for {e}")
    return out
