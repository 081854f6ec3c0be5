"""One declaration per host-GPU contract (vkclouds/scene/contracts.py): the generated includes
are what the declarations say, and the committed SPIR-V agrees with the numpy dtypes the host
fills: push-constant member offsets and sizes, specialisation-constant ids, descriptor layouts."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from support import ROOT

from vkclouds.gpu.pipelines import Binding, reflected_bindings
from vkclouds.scene import contracts as c
from vkclouds.spirv_reflect import instructions

SPIRV = ROOT / "spirv"


_OP_NAME, _OP_MEMBER_NAME, _OP_DECORATE, _OP_MEMBER_DECORATE = 5, 6, 71, 72


_OP_TYPE_STRUCT, _OP_TYPE_POINTER, _OP_VARIABLE = 30, 32, 59


_DEC_SPEC_ID, _DEC_OFFSET = 1, 35


def _string(words) -> str:
    raw = b"".join(struct.pack("<I", w) for w in words)
    return raw.split(b"\0", 1)[0].decode()


def _module(name: str):
    """names, member offsets, spec ids and the push-constant block's struct of a committed module."""
    names, offsets, spec, structs, pointers, push = {}, {}, {}, {}, {}, None
    for op, args in instructions((SPIRV / name).read_bytes()):
        if op == _OP_NAME:
            names[args[0]] = _string(args[1:])
        elif op == _OP_DECORATE and args[1] == _DEC_SPEC_ID:
            spec[args[0]] = args[2]
        elif op == _OP_MEMBER_DECORATE and args[2] == _DEC_OFFSET:
            offsets.setdefault(args[0], {})[args[1]] = args[3]
        elif op == _OP_TYPE_STRUCT:
            structs[args[0]] = list(args[1:])
        elif op == _OP_TYPE_POINTER:
            pointers[args[0]] = args[2]
        elif op == _OP_VARIABLE and args[2] == 9:  # PushConstant
            push = pointers[args[0]]
    return names, offsets, spec, structs, push


def test_the_includes_are_generated():
    for name in c.CONTRACT_FILES:
        assert (ROOT / "glsl" / "include" / name).read_text() == c.contract_glsl(name), f"{name}: run tools/compile_shaders.py"


def test_std430_dtypes():
    assert c.PATCH.dtype.itemsize == 32 and c.PATCH.dtype.fields["corners"][1] == 16
    assert c.BLOCK.dtype.itemsize == 32 and c.BLOCK.dtype.fields["first"][1] == 16
    assert c.CULL_PUSH.dtype.itemsize == 24
    assert c.NOISE_PUSH.dtype.itemsize == 96 and c.NOISE_PUSH.dtype.fields["key"][0].shape == (4, 4)
    from vulkan import ffi

    assert c.COMMAND.dtype.itemsize == ffi.sizeof("VkDrawIndexedIndirectCommand")


def test_constants_written_out_are_the_bindings_values():
    """Values the GPU layer spells as numbers, so that importing it never needs the loader."""
    import vulkan as vk
    from vulkan import ffi

    from vkclouds.gpu.commands import DRAW_READ_STAGES, INDIRECT_STRIDE
    from vkclouds.gpu.swapchain import PRESENT_SRC

    assert INDIRECT_STRIDE == ffi.sizeof("VkDrawIndexedIndirectCommand")
    stages = ("DRAW_INDIRECT", "VERTEX_INPUT", "VERTEX_SHADER", "TESSELLATION_CONTROL_SHADER", "TESSELLATION_EVALUATION_SHADER", "FRAGMENT_SHADER")
    want = 0
    for name in stages:
        want |= getattr(vk, f"VK_PIPELINE_STAGE_{name}_BIT")
    assert DRAW_READ_STAGES == want
    assert PRESENT_SRC == vk.VK_IMAGE_LAYOUT_PRESENT_SRC_KHR


@pytest.mark.parametrize("module", sorted(p.name for p in SPIRV.glob("*.spv")))
def test_push_constants_match_the_dtype(module):
    """Every module with push constants declares them once, in contracts.PUSH_BLOCKS: the block
    holds one member of the contract's struct, and its members' offsets in the SPIR-V are the
    dtype's, so the bytes the host packs land where the shader reads them."""
    names, offsets, _, structs, push = _module(module)
    if push is None:
        assert module not in c.PUSH_BLOCKS, f"{module} has no push constants"
        return
    assert module in c.PUSH_BLOCKS, f"{module}'s push constants are declared nowhere: add them to contracts.PUSH_BLOCKS"
    struct_ = c.PUSH_BLOCKS[module]
    (inner,) = structs[push]
    assert names[inner] == struct_.name
    dt = struct_.dtype
    assert [offsets[inner][i] for i in range(len(structs[inner]))] == [dt.fields[n][1] for n in dt.names]


@pytest.mark.parametrize(
    "module",
    sorted(
        p.name
        for p in SPIRV.glob("*.spv")
        if p.name not in ("fma.comp.spv", "display.vert.spv", "display.frag.spv", "cloud_mesh.vert.spv", "ui.frag.spv")
    ),
)
def test_spec_constant_ids_match(module):
    """Every specialisation constant a module declares has the id the contract gives its name."""
    declared = {s.name: s.id for s in (*c.CLOUD_SPECS, *c.NOISE_SPECS, c.CULL_GROUP, *c.UI_SPECS)} | {
        "S": c.SUBSAMPLES.id
    }  # noise.comp's name for it
    names, _, spec, _, _ = _module(module)
    named = {names[t]: sid for t, sid in spec.items() if t in names}
    assert named, f"{module} declares no named specialisation constant"
    for name, sid in named.items():
        assert declared.get(name) == sid, (module, name, sid)


def test_descriptor_layouts_come_from_reflection():
    from vkclouds.gpu.shaders import load_spirv
    from vkclouds.renderer.clouds import load_stage_code

    cloud = reflected_bindings(load_stage_code())
    assert [(b.binding, b.kind) for b in cloud] == [
        (0, "uniform_buffer"),
        (1, "sampled_image"),
        (2, "sampled_image"),
        (3, "sampled_image"),
        (6, "sampled_image"),
        (7, "sampled_image"),  # the surface buffer (the deferred path's light pass)
        (8, "sampled_image"),
    ]
    assert "frag" in cloud[0].stages and "vert" in cloud[2].stages
    cull = reflected_bindings({"cull.comp": load_spirv("cull.comp")})
    assert [b.kind for b in cull if b.binding >= 2] == ["storage_buffer"] * 4
    assert reflected_bindings({"noise.comp": load_spirv("noise.comp")}) == [Binding(0, "storage_image", ("comp",))]


def test_the_push_bytes_are_the_dtype():
    """The culling pass's push constants as the renderer packs them, field by field."""
    raw = np.array((7, 2, 5, 9, 1000, 33), c.CULL_PUSH.dtype).tobytes()
    assert struct.unpack("<6I", raw) == (7, 2, 5, 9, 1000, 33)


@pytest.mark.parametrize(
    "module, layout",
    [
        ("objects.vert.spv", "OBJECT_INPUT"),
        ("cloud_mesh.vert.spv", "CLOUD_MESH_INPUT"),
        ("cloud_mesh_direct.vert.spv", "CLOUD_MESH_INPUT"),
        ("clouds.vert.spv", "CORNER_INPUT"),
        ("clouds_far.vert.spv", "CORNER_INPUT"),
        ("clouds_ring.vert.spv", "CORNER_INPUT"),
        ("clouds_flat.vert.spv", "CORNER_INPUT"),
    ],
)
def test_the_vertex_inputs_are_the_dtypes_and_the_shaders(module, layout):
    """Each pipeline's vertex input is derived from the numpy dtype its buffer holds
    (renderer/pipelines.py: vertex_input), and is what the vertex shader reads: a location and a
    vector of as many floats for each of its inputs, a stride of the dtype's size."""
    from vkclouds.renderer import pipelines
    from vkclouds.spirv_reflect import interface

    spec = getattr(pipelines, layout)
    _, ins, _ = interface((SPIRV / module).read_bytes())
    width = {
        "VK_FORMAT_R32_SFLOAT": "float",
        "VK_FORMAT_R32G32_SFLOAT": "vec2",
        "VK_FORMAT_R32G32B32_SFLOAT": "vec3",
        "VK_FORMAT_R32G32B32A32_SFLOAT": "vec4",
    }
    assert sorted((loc, width[fmt]) for loc, _, fmt, _ in spec["vertex_attributes"]) == sorted((v.location, v.type) for v in ins)
    ((_, stride),) = spec["vertex_bindings"]
    ends = [off + 4 * {"float": 1, "vec2": 2, "vec3": 3, "vec4": 4}[width[fmt]] for _, _, fmt, off in spec["vertex_attributes"]]
    assert max(ends) <= stride


def test_a_vertex_input_refuses_what_is_no_float_vector():
    """A group of fields that are not consecutive float32s is no vertex attribute."""
    import numpy as np

    from vkclouds.renderer.pipelines import vertex_input

    with pytest.raises(ValueError, match="consecutive float32"):
        vertex_input(np.dtype([("a", np.float32), ("b", np.int32)]), (("a", "b"),))
    assert vertex_input(np.dtype([("p", np.float32, 3), ("w", np.float32)]))["vertex_attributes"][1] == (1, 0, "VK_FORMAT_R32_SFLOAT", 12)


def test_bindings_are_declared_by_name():
    """No shader writes a binding number: each is a NAME_BINDING of contracts.py (the host
    writes its descriptors by the same names), and every binding a module declares is one of them."""
    import re

    from vkclouds.spirv_reflect import reflect

    literal = re.compile(r"binding\s*=\s*\d")
    for src in sorted((ROOT / "glsl").rglob("*")):
        if src.is_file() and not src.name.endswith("_contract.glsl"):
            assert not literal.search(src.read_text()), f"{src.name} writes a binding number: declare it in vkclouds/scene/contracts.py"
    declared = {v.binding for v in vars(c).values() if isinstance(v, c.BindingId)}
    for spv in sorted(SPIRV.glob("*.spv")):
        for _, binding, _, _ in reflect(spv.read_bytes()).bindings:
            assert binding in declared, (spv.name, binding)
    host = ROOT / "vkclouds"
    for py in sorted(host.rglob("*.py")):
        assert not re.search(r"\.write_(image|buffer)\(\d", py.read_text()), f"{py.name} writes a descriptor by number"


def test_one_layout_format_for_both_rules():
    """contracts.Struct lays out std430 (buffers, push constants) and std140 (the Frame block)
    alike: a vec3 is 16-aligned in both, a block's size rounds to 16 under std140 alone."""
    s = (c.Field("float", "a"), c.Field("vec3", "b"), c.Field("float", "d"))
    for layout, size in (("std430", 32), ("std140", 32)):
        dt = c.Struct("S", s, "", layout=layout).dtype
        assert [dt.fields[n][1] for n in dt.names] == [0, 16, 28] and dt.itemsize == size
    small = (c.Field("float", "a"), c.Field("float", "b"))
    assert c.Struct("S", small, "").dtype.itemsize == 8
    assert c.Struct("S", small, "", layout="std140").dtype.itemsize == 16
    from vkclouds.scene.layouts import FRAME_BLOCK, FRAME_DTYPE

    assert FRAME_BLOCK.layout == "std140" and FRAME_DTYPE == FRAME_BLOCK.dtype
