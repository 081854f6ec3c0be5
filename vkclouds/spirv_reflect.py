"""Just enough SPIR-V reflection to build a pipeline layout for a user's shader: the entry
point's stage, descriptor bindings (set, binding, type, count) and whether push constants are used."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

# opcodes
_OP_ENTRY_POINT, _OP_DECORATE, _OP_CONSTANT = 15, 71, 43
_OP_TYPE_IMAGE, _OP_TYPE_SAMPLER, _OP_TYPE_SAMPLED_IMAGE = 25, 26, 27
_OP_TYPE_ARRAY, _OP_TYPE_RUNTIME_ARRAY, _OP_TYPE_STRUCT, _OP_TYPE_POINTER, _OP_VARIABLE = 28, 29, 30, 32, 59
_OP_TYPE_ACCEL = 5341
# decorations and storage classes
_DEC_BLOCK, _DEC_BUFFER_BLOCK, _DEC_BINDING, _DEC_SET = 2, 3, 33, 34
_SC_UNIFORM_CONSTANT, _SC_UNIFORM, _SC_PUSH, _SC_STORAGE_BUFFER = 0, 2, 9, 12
EXECUTION_MODELS = {0: "vert", 1: "tesc", 2: "tese", 3: "geom", 4: "frag", 5: "comp"}


@dataclass
class Reflection:
    stage: str | None = None
    bindings: list[tuple[int, int, str, int]] = field(default_factory=list)  # (set, binding, type, count)
    push_constants: bool = False


def reflect(code: bytes) -> Reflection:
    words = struct.unpack(f"<{len(code) // 4}I", code)
    types: dict[int, tuple] = {}
    consts: dict[int, int] = {}
    decos: dict[int, dict[int, int]] = {}
    variables: list[tuple[int, int, int]] = []  # (pointer type, id, storage class)
    out = Reflection()
    i = 5
    while i < len(words):
        count, op = words[i] >> 16, words[i] & 0xFFFF
        args = words[i + 1 : i + count]
        if count == 0:
            break
        if op == _OP_ENTRY_POINT and out.stage is None:
            out.stage = EXECUTION_MODELS.get(args[0])
        elif op == _OP_DECORATE:
            decos.setdefault(args[0], {})[args[1]] = args[2] if len(args) > 2 else 1
        elif op == _OP_CONSTANT and len(args) >= 3:
            consts[args[1]] = args[2]
        elif op == _OP_TYPE_IMAGE:
            types[args[0]] = ("image", args[2], args[6])  # dim, sampled
        elif op == _OP_TYPE_SAMPLER:
            types[args[0]] = ("sampler",)
        elif op == _OP_TYPE_SAMPLED_IMAGE:
            types[args[0]] = ("sampled_image",)
        elif op == _OP_TYPE_ARRAY:
            types[args[0]] = ("array", args[1], args[2])
        elif op == _OP_TYPE_RUNTIME_ARRAY:
            types[args[0]] = ("runtime_array", args[1])
        elif op == _OP_TYPE_STRUCT:
            types[args[0]] = ("struct",)
        elif op == _OP_TYPE_ACCEL:
            types[args[0]] = ("accel",)
        elif op == _OP_TYPE_POINTER:
            types[args[0]] = ("pointer", args[1], args[2])
        elif op == _OP_VARIABLE:
            variables.append((args[0], args[1], args[2]))
        i += count
    for ptr_type, vid, sc in variables:
        if sc == _SC_PUSH:
            out.push_constants = True
            continue
        if sc not in (_SC_UNIFORM_CONSTANT, _SC_UNIFORM, _SC_STORAGE_BUFFER):
            continue
        d = decos.get(vid, {})
        if _DEC_BINDING not in d:
            continue
        t = types.get(types[ptr_type][2], ("?",))
        n = 1
        while t[0] in ("array", "runtime_array"):
            n *= consts.get(t[2], 1) if t[0] == "array" else 1
            t = types.get(t[1], ("?",))
        kind = _descriptor_type(t, sc, decos.get(types[ptr_type][2], {}))
        out.bindings.append((d.get(_DEC_SET, 0), d[_DEC_BINDING], kind, n))
    return out


def _descriptor_type(t: tuple, sc: int, type_decos: dict) -> str:
    if sc == _SC_STORAGE_BUFFER:
        return "STORAGE_BUFFER"
    if sc == _SC_UNIFORM:
        return "STORAGE_BUFFER" if _DEC_BUFFER_BLOCK in type_decos else "UNIFORM_BUFFER"
    kind = t[0]
    if kind == "sampled_image":
        return "COMBINED_IMAGE_SAMPLER"
    if kind == "sampler":
        return "SAMPLER"
    if kind == "accel":
        return "ACCELERATION_STRUCTURE_KHR"
    if kind == "image":
        dim, sampled = t[1], t[2]
        if dim == 5:  # Buffer
            return "STORAGE_TEXEL_BUFFER" if sampled == 2 else "UNIFORM_TEXEL_BUFFER"
        if dim == 6:  # SubpassData
            return "INPUT_ATTACHMENT"
        return "STORAGE_IMAGE" if sampled == 2 else "SAMPLED_IMAGE"
    return "UNIFORM_BUFFER"
