"""Compute and graphics (tessellation-capable) pipeline builders, with their descriptor layouts.

As docs/ARCHITECTURE.md ("Facts about the vulkan package") says, every nested struct, array and string handed to a vkCreate* call is
bound to a local that lives until the call returns (the bindings copy nested structs by value
and the temporaries' strings would otherwise die early).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from vkclouds.errors import DeviceUnsuitable, ShaderError, VulkanError
from vkclouds.gpu._vk import GpuObject, call, ffi, vk
from vkclouds.gpu.shaders import ShaderModule, load_spirv
from vkclouds.spirv_reflect import push_constant_block, reflect

DESCRIPTOR_TYPES = {
    "storage_image": "VK_DESCRIPTOR_TYPE_STORAGE_IMAGE",
    "sampled_image": "VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER",
    "storage_buffer": "VK_DESCRIPTOR_TYPE_STORAGE_BUFFER",
    "uniform_buffer": "VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER",
}
STAGE_BITS = {
    "task": "VK_SHADER_STAGE_TASK_BIT_EXT",
    "mesh": "VK_SHADER_STAGE_MESH_BIT_EXT",
    "vert": "VK_SHADER_STAGE_VERTEX_BIT",
    "tesc": "VK_SHADER_STAGE_TESSELLATION_CONTROL_BIT",
    "tese": "VK_SHADER_STAGE_TESSELLATION_EVALUATION_BIT",
    "geom": "VK_SHADER_STAGE_GEOMETRY_BIT",
    "frag": "VK_SHADER_STAGE_FRAGMENT_BIT",
    "comp": "VK_SHADER_STAGE_COMPUTE_BIT",
    "rgen": "VK_SHADER_STAGE_RAYGEN_BIT_KHR",
    "rmiss": "VK_SHADER_STAGE_MISS_BIT_KHR",
    "rcall": "VK_SHADER_STAGE_CALLABLE_BIT_KHR",
    "rchit": "VK_SHADER_STAGE_CLOSEST_HIT_BIT_KHR",
    "rahit": "VK_SHADER_STAGE_ANY_HIT_BIT_KHR",
    "rint": "VK_SHADER_STAGE_INTERSECTION_BIT_KHR",
}
GRAPHICS_STAGES = ("task", "mesh", "vert", "tesc", "tese", "geom", "frag")  # in pipeline order


def stage_bit(stage: str) -> int:
    return getattr(vk, STAGE_BITS[stage])


@dataclass(frozen=True)
class Binding:
    """One descriptor binding of set 0: ``Binding(0, 'storage_image', stages=('comp',))``."""

    binding: int
    kind: str
    stages: tuple[str, ...] = ("comp",)


# spirv_reflect's descriptor types -> Binding kinds
_REFLECTED_KINDS = {
    "STORAGE_IMAGE": "storage_image",
    "COMBINED_IMAGE_SAMPLER": "sampled_image",
    "STORAGE_BUFFER": "storage_buffer",
    "UNIFORM_BUFFER": "uniform_buffer",
}


def reflected_bindings(modules: dict[str, bytes]) -> list[Binding]:
    """Set 0's descriptor bindings as the SPIR-V ``modules`` (name -> code) use them, each with the
    stages that use it: the layout comes from the shaders, never a copy by hand. A binding two
    modules declare as different types is a ShaderError naming both."""
    seen: dict[int, tuple[str, set[str], str]] = {}
    for name, code in modules.items():
        r = reflect(code)
        for dset, binding, kind, count in r.bindings:
            if r.used is not None and (dset, binding) not in r.used:
                continue  # declared by an include, never read: not part of this stage's layout
            if dset != 0 or count != 1 or kind not in _REFLECTED_KINDS:
                raise ShaderError(f"{name}: set {dset} binding {binding} ({kind} x {count}) is not a layout this renderer builds")
            kind = _REFLECTED_KINDS[kind]
            if binding in seen and seen[binding][0] != kind:
                raise ShaderError(f"binding {binding} is a {seen[binding][0]} in {seen[binding][2]} but a {kind} in {name}")
            seen.setdefault(binding, (kind, set(), name))[1].add(r.stage)
    order = tuple(STAGE_BITS)
    return [Binding(b, kind, tuple(s for s in order if s in stages)) for b, (kind, stages, _) in sorted(seen.items())]


def _spell(kind: str, count: int) -> str:
    name = kind.lower().replace("_", " ")
    return f"an array of {count} of {name}" if count != 1 else f"a {name}"


# descriptor type -> the feature that lets a binding of it be updated after bind
UAB_FEATURES = {
    "SAMPLER": "descriptorBindingSampledImageUpdateAfterBind",
    "COMBINED_IMAGE_SAMPLER": "descriptorBindingSampledImageUpdateAfterBind",
    "SAMPLED_IMAGE": "descriptorBindingSampledImageUpdateAfterBind",
    "STORAGE_IMAGE": "descriptorBindingStorageImageUpdateAfterBind",
    "UNIFORM_TEXEL_BUFFER": "descriptorBindingUniformTexelBufferUpdateAfterBind",
    "STORAGE_TEXEL_BUFFER": "descriptorBindingStorageTexelBufferUpdateAfterBind",
    "UNIFORM_BUFFER": "descriptorBindingUniformBufferUpdateAfterBind",
    "STORAGE_BUFFER": "descriptorBindingStorageBufferUpdateAfterBind",
}
# per-stage limit -> the descriptor types it counts
_STAGE_LIMITS = {
    "maxPerStageDescriptorSamplers": ("SAMPLER", "COMBINED_IMAGE_SAMPLER"),
    "maxPerStageDescriptorSampledImages": ("SAMPLED_IMAGE", "COMBINED_IMAGE_SAMPLER", "UNIFORM_TEXEL_BUFFER"),
    "maxPerStageDescriptorStorageImages": ("STORAGE_IMAGE", "STORAGE_TEXEL_BUFFER"),
    "maxPerStageDescriptorUniformBuffers": ("UNIFORM_BUFFER",),
    "maxPerStageDescriptorStorageBuffers": ("STORAGE_BUFFER",),
    "maxPerStageDescriptorInputAttachments": ("INPUT_ATTACHMENT",),
}


def _kinds(sets: dict) -> set[str]:
    return {kind for binds in sets.values() for kind, _, _ in binds.values()}


def _over_ordinary_limits(ctx, sets: dict) -> str:
    """What a stage uses beyond the device's per-stage descriptor limits ('' when nothing)."""
    for limit, kinds in _STAGE_LIMITS.items():
        per_stage: dict[int, int] = {}
        for binds in sets.values():
            for kind, n, flags in binds.values():
                if kind in kinds:
                    bit = 1
                    while bit <= flags:
                        if flags & bit:
                            per_stage[bit] = per_stage.get(bit, 0) + n
                        bit <<= 1
        if per_stage and max(per_stage.values()) > getattr(ctx.limits, limit):
            return f"a stage uses {max(per_stage.values())} descriptors against {limit} {getattr(ctx.limits, limit)}"
    return ""


def check_push_constants(ctx, stage: str, code: bytes) -> None:
    """ShaderError, in plain words, if the stage's push-constant block is larger than the
    device's maxPushConstantsSize (a layout of it would fail, or a layer message would talk of
    member offsets)."""
    name, nbytes = push_constant_block(code) or ("push constants", 0)
    limit = ctx.limits.maxPushConstantsSize
    if nbytes > limit:
        raise ShaderError(f"the push-constant block `{name}` of the {stage} stage is {nbytes} bytes; {ctx.device_name} allows {limit}")


_IMAGE_AND_SAMPLER = {"SAMPLED_IMAGE", "SAMPLER", "COMBINED_IMAGE_SAMPLER"}


def _combined(a: str, b: str) -> str | None:
    """The one descriptor type of a binding two variables declare as ``a`` and ``b``: the same
    type, or a combined image sampler where they are a sampled image and a sampler (HLSL's
    ``Texture2D t : register(t1)`` and ``SamplerState s : register(s1)``, as DXC and Slang put
    them at one binding, read one combined image sampler descriptor); None for types that
    cannot share a binding."""
    if a == b:
        return a
    return "COMBINED_IMAGE_SAMPLER" if {a, b} <= _IMAGE_AND_SAMPLER else None


class ReflectedLayout(GpuObject):
    """A pipeline layout of any shape, reflected from the SPIR-V of one pipeline's stages
    (``staged``: (stage, code) pairs): every set and binding they declare, of any descriptor
    type and count, with the stages that declare it, and a push-constant range of the device's
    largest size for the stages with push constants. It allocates no sets (check-shaders builds
    pipelines to see whether the driver takes them, never to draw). A binding two stages declare
    as different types (or counts) is a ShaderError naming both, before any driver call."""

    def __init__(self, ctx, staged: list[tuple[str, bytes]], what: str):
        super().__init__(ctx, f"the layout of {what}")
        sets: dict[int, dict[int, list]] = {}
        first: dict[tuple[int, int], tuple[str, int, str]] = {}  # the stage that declared each binding first
        push = 0
        for stage, code in staged:
            r = reflect(code)
            for dset, b, kind, n in r.bindings:
                seen = first.setdefault((dset, b), (kind, n, stage))
                both = _combined(seen[0], kind)
                if both is None or seen[1] != n:
                    # one binding, two types: a layout of either would crash the driver on the other stage
                    raise ShaderError(
                        f"set {dset} binding {b} is {_spell(seen[0], seen[1])} in the {seen[2]} stage but {_spell(kind, n)} in the {stage} stage"
                    )
                entry = sets.setdefault(dset, {}).setdefault(b, [kind, n, 0])
                entry[0] = both
                entry[2] |= stage_bit(stage)
            if r.push_constants:
                push |= stage_bit(stage)
                check_push_constants(ctx, stage, code)
        dev = ctx.device
        # more descriptors in a stage than the device's ordinary limits allow (a bindless texture
        # array, say) is what update-after-bind layouts are for: such a shader is judged by those
        # limits, with the layouts flagged, wherever the device has the features
        over = _over_ordinary_limits(ctx, sets)
        self.update_after_bind = bool(over) and any(UAB_FEATURES.get(k) in ctx.features for k in _kinds(sets))
        if over and not self.update_after_bind:
            raise DeviceUnsuitable(f"not checked on this device: {over}, and {ctx.device_name} has no update-after-bind descriptors for more")
        try:
            self.set_layouts = []
            for dset in range(max(sets) + 1 if sets else 0):
                items = sorted(sets.get(dset, {}).items())
                binds = [
                    vk.VkDescriptorSetLayoutBinding(
                        binding=b, descriptorType=getattr(vk, f"VK_DESCRIPTOR_TYPE_{kind}"), descriptorCount=n, stageFlags=flags
                    )
                    for b, (kind, n, flags) in items
                ]
                uab = [vk.VK_DESCRIPTOR_BINDING_UPDATE_AFTER_BIND_BIT if UAB_FEATURES.get(kind) in ctx.features else 0 for _, (kind, _, _) in items]
                if self.update_after_bind and any(uab):
                    flags_info = vk.VkDescriptorSetLayoutBindingFlagsCreateInfo(bindingCount=len(uab), pBindingFlags=uab)
                    linfo = vk.VkDescriptorSetLayoutCreateInfo(
                        pNext=flags_info,
                        flags=vk.VK_DESCRIPTOR_SET_LAYOUT_CREATE_UPDATE_AFTER_BIND_POOL_BIT,
                        bindingCount=len(binds),
                        pBindings=binds or None,
                    )
                else:
                    linfo = vk.VkDescriptorSetLayoutCreateInfo(bindingCount=len(binds), pBindings=binds or None)
                self.set_layouts.append(
                    self.own(
                        "VkDescriptorSetLayout",
                        call(vk.vkCreateDescriptorSetLayout, dev, linfo, None, what=f"creating a descriptor layout of {what}"),
                        lambda h: vk.vkDestroyDescriptorSetLayout(dev, h, None),
                    )
                )
            ranges = [vk.VkPushConstantRange(stageFlags=push, offset=0, size=ctx.limits.maxPushConstantsSize)] if push else []
            layouts = list(self.set_layouts)
            pinfo = vk.VkPipelineLayoutCreateInfo(
                setLayoutCount=len(layouts), pSetLayouts=layouts or None, pushConstantRangeCount=len(ranges), pPushConstantRanges=ranges or None
            )
            self.layout = self.own(
                "VkPipelineLayout",
                call(vk.vkCreatePipelineLayout, dev, pinfo, None, what=f"creating the pipeline layout of {what}"),
                lambda h: vk.vkDestroyPipelineLayout(dev, h, None),
            )
        except BaseException:
            self.close()
            raise


def _stage_mask(stages) -> int:
    mask = 0
    for s in stages:
        mask |= getattr(vk, STAGE_BITS[s])
    return mask


def _spec_info(spec: dict[int, int | float | bool] | None):
    """(VkSpecializationInfo or None, keepalive list) from ``{constant_id: value}``."""
    if not spec:
        return None, []
    data = b""
    entries = []
    for i, (cid, value) in enumerate(sorted(spec.items())):
        if isinstance(value, bool):
            data += struct.pack("<I", int(value))
        elif isinstance(value, int):
            data += struct.pack("<I" if value >= 0 else "<i", value)
        else:
            data += struct.pack("<f", float(value))
        entries.append(vk.VkSpecializationMapEntry(constantID=cid, offset=4 * i, size=4))
    blob = ffi.new("char[]", data)
    info = vk.VkSpecializationInfo(mapEntryCount=len(entries), pMapEntries=entries, dataSize=len(data), pData=blob)
    return info, [blob, entries, info]


class PipelineLayout(GpuObject):
    """Descriptor-set layout (set 0) + push-constant range + pipeline layout, and a descriptor pool."""

    def __init__(self, ctx, bindings: list[Binding], push_size: int, push_stages: tuple[str, ...], max_sets: int, what: str):
        super().__init__(ctx, f"the layout of {what}")
        self.bindings, self.push_size, self.what = list(bindings), push_size, what
        self.push_stage_mask = _stage_mask(push_stages)
        self.set_layout = self.layout = self.pool = None
        dev = ctx.device
        try:
            lb = [
                vk.VkDescriptorSetLayoutBinding(
                    binding=b.binding,
                    descriptorType=getattr(vk, DESCRIPTOR_TYPES[b.kind]),
                    descriptorCount=1,
                    stageFlags=_stage_mask(b.stages),
                )
                for b in self.bindings
            ]
            linfo = vk.VkDescriptorSetLayoutCreateInfo(bindingCount=len(lb), pBindings=lb or None)
            self.set_layout = self.own(
                "VkDescriptorSetLayout",
                call(vk.vkCreateDescriptorSetLayout, dev, linfo, None, what=f"creating the descriptor layout of {what}"),
                lambda h: vk.vkDestroyDescriptorSetLayout(dev, h, None),
            )
            ranges = [vk.VkPushConstantRange(stageFlags=self.push_stage_mask, offset=0, size=push_size)] if push_size else []
            if push_size > ctx.limits.maxPushConstantsSize:
                raise VulkanError(f"{what}: {push_size} bytes of push constants exceed maxPushConstantsSize {ctx.limits.maxPushConstantsSize}")
            set_layouts = [self.set_layout]
            pinfo = vk.VkPipelineLayoutCreateInfo(
                setLayoutCount=1, pSetLayouts=set_layouts, pushConstantRangeCount=len(ranges), pPushConstantRanges=ranges or None
            )
            self.layout = self.own(
                "VkPipelineLayout",
                call(vk.vkCreatePipelineLayout, dev, pinfo, None, what=f"creating the pipeline layout of {what}"),
                lambda h: vk.vkDestroyPipelineLayout(dev, h, None),
            )
            if self.bindings:
                counts: dict[str, int] = {}
                for b in self.bindings:
                    counts[b.kind] = counts.get(b.kind, 0) + max_sets
                sizes = [vk.VkDescriptorPoolSize(type=getattr(vk, DESCRIPTOR_TYPES[k]), descriptorCount=n) for k, n in counts.items()]
                dinfo = vk.VkDescriptorPoolCreateInfo(
                    flags=vk.VK_DESCRIPTOR_POOL_CREATE_FREE_DESCRIPTOR_SET_BIT, maxSets=max_sets, poolSizeCount=len(sizes), pPoolSizes=sizes
                )
                # the pool frees its sets when it goes
                self.pool = self.own(
                    "VkDescriptorPool",
                    call(vk.vkCreateDescriptorPool, dev, dinfo, None, what=f"creating the descriptor pool of {what}"),
                    lambda h: vk.vkDestroyDescriptorPool(dev, h, None),
                )
        except BaseException:
            self.close()
            raise

    def allocate_set(self) -> DescriptorSet:
        self.alive()
        return DescriptorSet(self)

    def push(self, cmd, data: bytes) -> None:
        """Record push constants; the cffi copy is kept alive by the command buffer."""
        if len(data) != self.push_size:
            raise VulkanError(f"{self.what}: push constants are {len(data)} bytes, the layout says {self.push_size}")
        blob = cmd.keep_alive(ffi.new("char[]", bytes(data)))
        vk.lib.vkCmdPushConstants(cmd.handle, self.layout, self.push_stage_mask, 0, len(data), blob)


class DescriptorSet:
    """A set allocated from a PipelineLayout's pool; writes take our Image/Buffer/Sampler objects."""

    def __init__(self, layout: PipelineLayout):
        self.layout = layout
        layouts = [layout.set_layout]
        info = vk.VkDescriptorSetAllocateInfo(descriptorPool=layout.pool, descriptorSetCount=1, pSetLayouts=layouts)
        self.handle = call(vk.vkAllocateDescriptorSets, layout.ctx.device, info, what=f"allocating a descriptor set for {layout.what}")[0]

    def _kind(self, binding: int) -> str:
        for b in self.layout.bindings:
            if b.binding == binding:
                return b.kind
        raise VulkanError(f"{self.layout.what} has no binding {binding}")

    def write_image(self, binding: int, image, sampler=None, layout: str | None = None) -> None:
        kind = self._kind(binding)
        if layout is None:
            layout = "VK_IMAGE_LAYOUT_GENERAL" if kind == "storage_image" else "VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL"
        infos = [vk.VkDescriptorImageInfo(sampler=sampler.handle if sampler else None, imageView=image.view, imageLayout=getattr(vk, layout))]
        w = vk.VkWriteDescriptorSet(
            dstSet=self.handle, dstBinding=binding, descriptorCount=1, descriptorType=getattr(vk, DESCRIPTOR_TYPES[kind]), pImageInfo=infos
        )
        vk.vkUpdateDescriptorSets(self.layout.ctx.device, 1, [w], 0, None)

    def write_buffer(self, binding: int, buffer, offset: int = 0, size: int | None = None) -> None:
        kind = self._kind(binding)
        infos = [vk.VkDescriptorBufferInfo(buffer=buffer.handle, offset=offset, range=size or buffer.size - offset)]
        w = vk.VkWriteDescriptorSet(
            dstSet=self.handle, dstBinding=binding, descriptorCount=1, descriptorType=getattr(vk, DESCRIPTOR_TYPES[kind]), pBufferInfo=infos
        )
        vk.vkUpdateDescriptorSets(self.layout.ctx.device, 1, [w], 0, None)


class _Pipeline(GpuObject):
    bind_point: int

    def _setup(self, ctx, label: str, layout) -> None:
        super().__init__(ctx, label)
        self.handle = None
        self.layout = layout  # a shared layout is not ours; one made here is kept (closed with us)

    def _finish(self, handle) -> None:
        dev = self.ctx.device
        self.handle = self.own("VkPipeline", handle, lambda h: vk.vkDestroyPipeline(dev, h, None))

    def bind(self, cmd, descriptor_set: DescriptorSet | None = None) -> None:
        self.alive()
        vk.lib.vkCmdBindPipeline(cmd.handle, self.bind_point, self.handle)
        if descriptor_set is not None:
            sets = ffi.new("VkDescriptorSet[1]", [descriptor_set.handle])
            vk.lib.vkCmdBindDescriptorSets(cmd.handle, self.bind_point, self.layout.layout, 0, 1, sets, 0, ffi.NULL)


class ComputePipeline(_Pipeline):
    """``ComputePipeline(ctx, 'noise.comp', [Binding(0, 'storage_image')], push_size=32, spec={0: 64})``."""

    def __init__(
        self,
        ctx,
        shader: str | bytes,
        bindings: list[Binding] = (),
        *,
        push_size: int = 0,
        spec: dict | None = None,
        max_sets: int = 4,
        layout: PipelineLayout | None = None,
        label: str | None = None,
        dispatch_base: bool = False,
    ):
        """``dispatch_base``: the pipeline may be dispatched in parts (``dispatch(base=...)``,
        vkCmdDispatchBase, Vulkan 1.1 core)."""
        self.bind_point = vk.VK_PIPELINE_BIND_POINT_COMPUTE
        self._setup(ctx, label or (shader if isinstance(shader, str) else "a compute shader"), layout)
        try:
            if layout is None:
                self.layout = self.keep(PipelineLayout(ctx, list(bindings), push_size, ("comp",), max_sets, self.label))
            code = load_spirv(shader) if isinstance(shader, str) else shader
            module = self.keep(ShaderModule(ctx, code, self.label))
            spec_info, keep = _spec_info(spec)
            entry = ffi.new("char[]", b"main")
            stage = vk.VkPipelineShaderStageCreateInfo(
                stage=vk.VK_SHADER_STAGE_COMPUTE_BIT, module=module.handle, pName=entry, pSpecializationInfo=spec_info
            )
            flags = 0x10 if dispatch_base else 0  # VK_PIPELINE_CREATE_DISPATCH_BASE_BIT (1.1 core; the vulkan package maps the name to None)
            info = vk.VkComputePipelineCreateInfo(flags=flags, stage=stage, layout=self.layout.layout)
            handles = call(vk.vkCreateComputePipelines, ctx.device, None, 1, [info], None, what=f"creating the compute pipeline {self.label}")
            del keep, entry
            self._finish(handles[0])
        except BaseException:
            self.close()
            raise

    def dispatch(
        self, cmd, groups: tuple[int, int, int], descriptor_set=None, push: bytes | None = None, base: tuple[int, int, int] | None = None
    ) -> None:
        """``groups`` workgroups (from workgroup ``base``: a pipeline made with dispatch_base)."""
        self.bind(cmd, descriptor_set)
        if push is not None:
            self.layout.push(cmd, push)
        if base is None:
            vk.vkCmdDispatch(cmd.handle, *groups)
        else:
            vk.vkCmdDispatchBase(cmd.handle, *base, *groups)


@dataclass
class GraphicsState:
    """Fixed-function state of a graphics pipeline (dynamic viewport and scissor)."""

    topology: str = "VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST"
    patch_control_points: int = 0  # > 0 with tessellation stages
    polygon_mode: str = "VK_POLYGON_MODE_FILL"
    cull_mode: str = "VK_CULL_MODE_NONE"
    front_face: str = "VK_FRONT_FACE_COUNTER_CLOCKWISE"
    depth_test: bool = True
    depth_write: bool = True
    depth_compare: str = "VK_COMPARE_OP_LESS_OR_EQUAL"
    samples: int = 1
    blend: bool = False
    # vertex input: [(binding, stride)], [(location, binding, VK_FORMAT_..., offset)]
    vertex_bindings: tuple = ()
    vertex_attributes: tuple = ()
    color_attachments: int = 1  # of the subpass (VK_ATTACHMENT_UNUSED ones included)
    write_mask: tuple = ()  # per colour attachment, whether the pipeline writes it (empty: every one)
    depth_stencil: bool = True  # False: the subpass has no depth attachment (no depth-stencil state)


class GraphicsPipeline(_Pipeline):
    """Graphics pipeline from ``stages={'vert': 'clouds.vert', 'tesc': ..., 'tese': ..., 'frag': ...}``
    (SPIR-V names or bytes) for one subpass of ``render_pass``."""

    def __init__(
        self,
        ctx,
        stages: dict[str, str | bytes],
        render_pass,
        state: GraphicsState,
        bindings: list[Binding] = (),
        *,
        push_size: int = 0,
        push_stages: tuple[str, ...] = ("vert",),
        spec: dict | None = None,
        max_sets: int = 4,
        layout: PipelineLayout | None = None,
        label: str = "a graphics pipeline",
    ):
        self.bind_point = vk.VK_PIPELINE_BIND_POINT_GRAPHICS
        self._setup(ctx, label, layout)
        tess = "tesc" in stages or "tese" in stages
        try:
            if tess and not ("tesc" in stages and "tese" in stages):
                raise VulkanError(f"{label}: tessellation needs both 'tesc' and 'tese' stages")
            if tess and state.patch_control_points < 1:
                raise VulkanError(f"{label}: tessellation needs patch_control_points >= 1")
            if layout is None:
                self.layout = self.keep(PipelineLayout(ctx, list(bindings), push_size, push_stages, max_sets, label))
            spec_info, keep = _spec_info(spec)
            entry = ffi.new("char[]", b"main")
            stage_infos = []
            mesh = "mesh" in stages
            for name in GRAPHICS_STAGES:
                if name not in stages:
                    continue
                src = stages[name]
                code = load_spirv(src) if isinstance(src, str) else src
                module = self.keep(ShaderModule(ctx, code, src if isinstance(src, str) else f"{label} ({name})"))
                stage_infos.append(
                    vk.VkPipelineShaderStageCreateInfo(stage=stage_bit(name), module=module.handle, pName=entry, pSpecializationInfo=spec_info)
                )
            vb = [vk.VkVertexInputBindingDescription(binding=b, stride=s, inputRate=vk.VK_VERTEX_INPUT_RATE_VERTEX) for b, s in state.vertex_bindings]
            va = [
                vk.VkVertexInputAttributeDescription(location=loc, binding=b, format=getattr(vk, f), offset=o)
                for loc, b, f, o in state.vertex_attributes
            ]
            vertex_input = vk.VkPipelineVertexInputStateCreateInfo(
                vertexBindingDescriptionCount=len(vb),
                pVertexBindingDescriptions=vb or None,
                vertexAttributeDescriptionCount=len(va),
                pVertexAttributeDescriptions=va or None,
            )
            topology = "VK_PRIMITIVE_TOPOLOGY_PATCH_LIST" if tess else state.topology
            input_assembly = vk.VkPipelineInputAssemblyStateCreateInfo(topology=getattr(vk, topology))
            tess_state = vk.VkPipelineTessellationStateCreateInfo(patchControlPoints=state.patch_control_points) if tess else None
            viewport = vk.VkPipelineViewportStateCreateInfo(viewportCount=1, scissorCount=1)
            raster = vk.VkPipelineRasterizationStateCreateInfo(
                polygonMode=getattr(vk, state.polygon_mode),
                cullMode=getattr(vk, state.cull_mode),
                frontFace=getattr(vk, state.front_face),
                lineWidth=1.0,
            )
            multisample = vk.VkPipelineMultisampleStateCreateInfo(rasterizationSamples=state.samples)
            depth = vk.VkPipelineDepthStencilStateCreateInfo(
                depthTestEnable=state.depth_test, depthWriteEnable=state.depth_write, depthCompareOp=getattr(vk, state.depth_compare)
            )
            mask = vk.VK_COLOR_COMPONENT_R_BIT | vk.VK_COLOR_COMPONENT_G_BIT | vk.VK_COLOR_COMPONENT_B_BIT | vk.VK_COLOR_COMPONENT_A_BIT
            attach = [
                vk.VkPipelineColorBlendAttachmentState(
                    blendEnable=state.blend and (not state.write_mask or state.write_mask[i]),
                    srcColorBlendFactor=vk.VK_BLEND_FACTOR_SRC_ALPHA,
                    dstColorBlendFactor=vk.VK_BLEND_FACTOR_ONE_MINUS_SRC_ALPHA,
                    colorBlendOp=vk.VK_BLEND_OP_ADD,
                    srcAlphaBlendFactor=vk.VK_BLEND_FACTOR_ONE,
                    dstAlphaBlendFactor=vk.VK_BLEND_FACTOR_ONE_MINUS_SRC_ALPHA,
                    alphaBlendOp=vk.VK_BLEND_OP_ADD,
                    colorWriteMask=mask if not state.write_mask or state.write_mask[i] else 0,
                )
                for i in range(state.color_attachments)
            ]
            blend = vk.VkPipelineColorBlendStateCreateInfo(attachmentCount=len(attach), pAttachments=attach or None)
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
                pDepthStencilState=depth if state.depth_stencil else None,
                pColorBlendState=blend,
                pDynamicState=dynamic,
                layout=self.layout.layout,
                renderPass=render_pass,
                subpass=0,
            )
            handles = call(vk.vkCreateGraphicsPipelines, ctx.device, None, 1, [info], None, what=f"creating {label}")
            del keep, entry
            self._finish(handles[0])
        except BaseException:
            self.close()
            raise
