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
    # (set, binding) of the bindings the entry point uses; None before SPIR-V 1.4, whose entry
    # points list only their inputs and outputs
    used: set[tuple[int, int]] | None = None


def instructions(code: bytes):
    """(opcode, operand words) of each instruction after the 5-word header, in order (spirv-val
    counts them from 1)."""
    words = struct.unpack(f"<{len(code) // 4}I", code[: len(code) // 4 * 4])
    i = 5
    while i < len(words):
        count, op = words[i] >> 16, words[i] & 0xFFFF
        if count == 0:
            break
        yield op, words[i + 1 : i + count]
        i += count


def reflect(code: bytes) -> Reflection:
    t = _tables(code)
    out = Reflection(stage=EXECUTION_MODELS.get(t.model))
    version = struct.unpack_from("<I", code, 4)[0] if len(code) >= 8 else 0
    used = set()
    for ptr_type, vid, sc in t.variables:
        if sc == _SC_PUSH:
            out.push_constants = True
            continue
        binding = _binding(t, ptr_type, vid, sc)
        if binding is not None:
            out.bindings.append(binding)
            if vid in t.interface:
                used.add(binding[:2])
    if version >= 0x00010400:
        out.used = used
    return out


def _binding(t, ptr_type: int, vid: int, sc: int) -> tuple[int, int, str, int] | None:
    """(set, binding, descriptor type, count) of a global variable, or None if it is no descriptor."""
    d = t.decos.get(vid, {})
    if sc not in (_SC_UNIFORM_CONSTANT, _SC_UNIFORM, _SC_STORAGE_BUFFER) or _DEC_BINDING not in d:
        return None
    pointee = t.types[ptr_type][2]  # (OpTypePointer: storage class, pointee)
    ty = t.types.get(pointee, (None,))
    n = 1
    while ty[0] in (_OP_TYPE_ARRAY, _OP_TYPE_RUNTIME_ARRAY):
        n *= t.consts.get(ty[2], 1) if ty[0] == _OP_TYPE_ARRAY else 1
        ty = t.types.get(ty[1], (None,))
    return d.get(_DEC_SET, 0), d[_DEC_BINDING], _descriptor_type(ty, sc, t.decos.get(pointee, {})), n


def _descriptor_type(ty: tuple, sc: int, type_decos: dict) -> str:
    """The descriptor type of a variable of storage class ``sc`` whose (array element) type is
    ``ty`` (the tables' (opcode, operands)) and whose pointee is decorated ``type_decos``."""
    if sc == _SC_STORAGE_BUFFER:
        return "STORAGE_BUFFER"
    if sc == _SC_UNIFORM:
        return "STORAGE_BUFFER" if _DEC_BUFFER_BLOCK in type_decos else "UNIFORM_BUFFER"
    if ty[0] == _OP_TYPE_IMAGE:
        dim, sampled = ty[2], ty[6]
        if dim == 5:  # Buffer
            return "STORAGE_TEXEL_BUFFER" if sampled == 2 else "UNIFORM_TEXEL_BUFFER"
        if dim == 6:  # SubpassData
            return "INPUT_ATTACHMENT"
        return "STORAGE_IMAGE" if sampled == 2 else "SAMPLED_IMAGE"
    return {_OP_TYPE_SAMPLED_IMAGE: "COMBINED_IMAGE_SAMPLER", _OP_TYPE_SAMPLER: "SAMPLER", _OP_TYPE_ACCEL: "ACCELERATION_STRUCTURE_KHR"}.get(
        ty[0], "UNIFORM_BUFFER"
    )


# ---------------------------------------------------------------- stage interfaces
_OP_NAME, _OP_MEMBER_DECORATE, _OP_MEMBER_NAME = 5, 72, 6
_OP_TYPE_INT, _OP_TYPE_FLOAT, _OP_TYPE_VECTOR, _OP_TYPE_MATRIX, _OP_TYPE_BOOL = 21, 22, 23, 24, 20
_DEC_LOCATION, _DEC_COMPONENT, _DEC_BUILTIN, _DEC_PATCH = 30, 31, 11, 15
_DEC_PER_VERTEX = 5285  # PerVertexKHR: a fragment input of every vertex of the primitive (pervertexEXT), an array of 3
_SC_INPUT, _SC_OUTPUT = 1, 3
# stages whose per-vertex inputs (and, for tesc and mesh, outputs) are arrays over vertices
_ARRAYED_IN = {"tesc", "tese", "geom"}
_ARRAYED_OUT = {"tesc", "mesh"}
EXECUTION_MODEL_NAMES = {
    **EXECUTION_MODELS,
    5267: "task",
    5268: "mesh",
    5364: "task",
    5365: "mesh",
    5313: "rgen",
    5314: "rint",
    5315: "rahit",
    5316: "rchit",
    5317: "rmiss",
    5318: "rcall",
}


@dataclass
class Variable:
    name: str
    location: int
    component: int
    type: str  # GLSL-like: float, vec3, ivec2, mat4, float[2], struct
    patch: bool = False


def interface(code: bytes) -> tuple[str | None, list[Variable], list[Variable]]:
    """The entry point's stage and its user-defined inputs and outputs (built-ins left out;
    the per-vertex array of arrayed stages, and of pervertexEXT fragment inputs, stripped)."""
    t = _tables(code)
    stage = EXECUTION_MODEL_NAMES.get(t.model)
    ins: list[Variable] = []
    outs: list[Variable] = []
    for ptr, vid, sc in t.variables:
        if sc in (_SC_INPUT, _SC_OUTPUT):
            (ins if sc == _SC_INPUT else outs).extend(_stage_variables(t, stage, ptr, vid, sc))
    return stage, ins, outs


def _stage_variables(t, stage: str | None, ptr: int, vid: int, sc: int) -> list[Variable]:
    """The user-defined variables one Input or Output variable holds: itself, or an interface
    block's members, each at its own location (as linking matches them); none for a built-in."""
    d = t.decos.get(vid, {})
    pointer = t.types.get(ptr, (None,))
    if _DEC_BUILTIN in d or pointer[0] != _OP_TYPE_POINTER:
        return []
    tid = pointer[2]
    patch = _DEC_PATCH in d
    arrayed = (sc == _SC_INPUT and (stage in _ARRAYED_IN or _DEC_PER_VERTEX in d)) or (sc == _SC_OUTPUT and stage in _ARRAYED_OUT)
    if arrayed and not patch and t.types.get(tid, (None,))[0] in (_OP_TYPE_ARRAY, _OP_TYPE_RUNTIME_ARRAY):
        tid = t.types[tid][1]
    ty = t.types.get(tid, (None,))
    name = t.names.get(vid, f"%{vid}")
    if ty[0] != _OP_TYPE_STRUCT:
        return [Variable(name, d[_DEC_LOCATION], d.get(_DEC_COMPONENT, 0), _spell(t, tid), patch)] if _DEC_LOCATION in d else []
    if any(_DEC_BUILTIN in t.member.get((tid, i), {}) for i in range(len(ty) - 1)):
        return []  # gl_PerVertex
    out, loc = [], d.get(_DEC_LOCATION)
    for i, member in enumerate(ty[1:]):
        loc = t.member.get((tid, i), {}).get(_DEC_LOCATION, loc)
        if loc is None:
            break
        out.append(Variable(f"{t.names.get(tid) or name}.{t.member_names.get((tid, i), i)}", loc, 0, _spell(t, member), patch))
        loc += _slots(t, member)
    return out


_VECTOR_PREFIX = {"float": "", "int": "i", "uint": "u", "bool": "b", "float64": "d"}


def _spell(t, tid: int) -> str:
    """A type as GLSL spells it: float, vec3, ivec2, mat4, mat3x2, float[2], struct{...}."""
    ty = t.types.get(tid, (None,))
    op = ty[0]
    if op == _OP_TYPE_FLOAT:
        return "float" if ty[1] == 32 else f"float{ty[1]}"
    if op == _OP_TYPE_INT:
        return ("int" if ty[2] else "uint") + ("" if ty[1] == 32 else str(ty[1]))
    if op == _OP_TYPE_VECTOR:
        base = _spell(t, ty[1])
        return f"{_VECTOR_PREFIX.get(base, base + '_')}vec{ty[2]}"
    if op == _OP_TYPE_MATRIX:
        col = t.types.get(ty[1], (None, 0, 0))
        return f"mat{ty[2]}" if col[2] == ty[2] else f"mat{ty[2]}x{col[2]}"
    if op == _OP_TYPE_ARRAY:
        return f"{_spell(t, ty[1])}[{t.consts.get(ty[2], '?')}]"
    if op == _OP_TYPE_RUNTIME_ARRAY:
        return f"{_spell(t, ty[1])}[]"
    if op == _OP_TYPE_STRUCT:
        return "struct{" + ", ".join(_spell(t, m) for m in ty[1:]) + "}"
    return {_OP_TYPE_BOOL: "bool"}.get(op, "?")


def _slots(t, tid: int) -> int:
    """Locations a value of the type takes (64-bit three- and four-component vectors two)."""
    ty = t.types.get(tid, (None,))
    if ty[0] == _OP_TYPE_VECTOR:
        return 2 if t.types.get(ty[1], (None, 32))[1] == 64 and ty[2] > 2 else 1
    if ty[0] == _OP_TYPE_MATRIX:
        return ty[2] * _slots(t, ty[1])
    if ty[0] == _OP_TYPE_ARRAY:
        return t.consts.get(ty[2], 1) * _slots(t, ty[1])
    if ty[0] == _OP_TYPE_STRUCT:
        return sum(_slots(t, m) for m in ty[1:])
    return 1


_OP_EXECUTION_MODE = 16
MODE_OUTPUT_VERTICES = 26
MODE_INPUT_POINTS, MODE_INPUT_LINES, MODE_INPUT_LINES_ADJ, MODE_INPUT_TRIANGLES_ADJ = 19, 20, 21, 23


def execution_modes(code: bytes) -> dict[int, list[int]]:
    """The entry point's execution modes: mode -> its operands."""
    return {args[1]: list(args[2:]) for op, args in instructions(code) if op == _OP_EXECUTION_MODE}


# ---------------------------------------------------------------- push constants and input attachments
_DEC_ARRAY_STRIDE, _DEC_MATRIX_STRIDE, _DEC_OFFSET, _DEC_INPUT_ATTACHMENT_INDEX = 6, 7, 35, 43
_TYPE_OPS = (
    _OP_TYPE_SAMPLER,
    _OP_TYPE_SAMPLED_IMAGE,
    _OP_TYPE_ACCEL,
    _OP_TYPE_BOOL,
    _OP_TYPE_INT,
    _OP_TYPE_FLOAT,
    _OP_TYPE_VECTOR,
    _OP_TYPE_MATRIX,
    _OP_TYPE_IMAGE,
    _OP_TYPE_ARRAY,
    _OP_TYPE_RUNTIME_ARRAY,
    _OP_TYPE_STRUCT,
    _OP_TYPE_POINTER,
)


@dataclass
class _Tables:
    """One pass over a module: its first entry point's execution model and interface ids, its
    types (id -> (opcode, operands after the id)), constants, names, member names, decorations,
    member decorations and global variables (pointer type, id, storage class)."""

    model: int | None = None
    interface: set = field(default_factory=set)
    types: dict = field(default_factory=dict)
    consts: dict = field(default_factory=dict)
    names: dict = field(default_factory=dict)
    member_names: dict = field(default_factory=dict)
    decos: dict = field(default_factory=dict)
    member: dict = field(default_factory=dict)
    variables: list = field(default_factory=list)


def _string(words) -> str:
    """A nul-terminated literal string packed into words."""
    return struct.pack(f"<{len(words)}I", *words).split(b"\0", 1)[0].decode("utf-8", "replace")


def _entry_point(t: _Tables, args) -> None:
    if t.model is not None:
        return
    t.model = args[0]
    # the name is a nul-terminated string packed into words; the interface ids follow
    i = 2
    while i < len(args) and all(args[i] >> (8 * k) & 0xFF for k in range(4)):
        i += 1
    t.interface = set(args[i + 1 :])


def _tables(code: bytes) -> _Tables:
    t = _Tables()
    for op, args in instructions(code):
        if op == _OP_ENTRY_POINT:
            _entry_point(t, args)
        elif op == _OP_NAME:
            t.names[args[0]] = _string(args[1:])
        elif op == _OP_MEMBER_NAME and len(args) > 2:
            t.member_names[(args[0], args[1])] = _string(args[2:])
        elif op == _OP_DECORATE:
            t.decos.setdefault(args[0], {})[args[1]] = args[2] if len(args) > 2 else 1
        elif op == _OP_MEMBER_DECORATE and len(args) > 3:
            t.member.setdefault((args[0], args[1]), {})[args[2]] = args[3]
        elif op == _OP_CONSTANT and len(args) >= 3:
            t.consts[args[1]] = args[2]
        elif op in _TYPE_OPS:
            t.types[args[0]] = (op, *args[1:])
        elif op == _OP_VARIABLE:
            t.variables.append((args[0], args[1], args[2]))
    return t


def push_constant_block(code: bytes) -> tuple[str, int] | None:
    """The push-constant block's type name and size in bytes (its last member's offset plus that
    member's size, from the Offset, ArrayStride and MatrixStride decorations), or None."""
    t = _tables(code)
    push_ptr = next((ptr for ptr, _, sc in t.variables if sc == _SC_PUSH), None)
    if push_ptr is None:
        return None

    def size(tid: int, matrix_stride: int = 0) -> int:
        op, *a = t.types.get(tid, (_OP_TYPE_BOOL,))
        if op in (_OP_TYPE_INT, _OP_TYPE_FLOAT):
            return a[0] // 8
        if op == _OP_TYPE_BOOL:
            return 4
        if op == _OP_TYPE_VECTOR:
            return a[1] * size(a[0])
        if op == _OP_TYPE_MATRIX:
            return a[1] * (matrix_stride or size(a[0]))
        if op == _OP_TYPE_ARRAY:
            return t.consts.get(a[1], 1) * t.decos.get(tid, {}).get(_DEC_ARRAY_STRIDE, size(a[0]))
        if op == _OP_TYPE_STRUCT:
            end = 0
            for i, m in enumerate(a):
                d = t.member.get((tid, i), {})
                end = max(end, d.get(_DEC_OFFSET, end) + size(m, d.get(_DEC_MATRIX_STRIDE, 0)))
            return end
        return 0

    block = t.types[push_ptr][2]  # (OpTypePointer: storage class, pointee)
    return t.names.get(block, "push constants"), size(block)


def input_attachments(code: bytes) -> dict[int, str]:
    """The input attachments a fragment shader reads (subpassInput): index -> its element type
    ("float", "int" or "uint")."""
    t = _tables(code)
    out = {}
    for ptr, vid, _ in t.variables:
        index = t.decos.get(vid, {}).get(_DEC_INPUT_ATTACHMENT_INDEX)
        if index is None or ptr not in t.types:
            continue
        ty = t.types.get(t.types[ptr][2], (None,))
        count = 1
        if ty[0] == _OP_TYPE_ARRAY:  # subpassInput x[N]: N consecutive indices
            count = t.consts.get(ty[2], 1)
            ty = t.types.get(ty[1], (None,))
        if ty[0] == _OP_TYPE_IMAGE and ty[2] == 6:  # Dim SubpassData
            sampled = t.types.get(ty[1], (_OP_TYPE_FLOAT,))
            kind = "float" if sampled[0] == _OP_TYPE_FLOAT else ("int" if sampled[2] else "uint")
            for k in range(count):
                out[index + k] = kind
    return out


# ---------------------------------------------------------------- what a module asks of the device
_OP_SOURCE_EXTENSION, _OP_EXTENSION, _OP_CAPABILITY = 4, 10, 17


def capabilities(code: bytes) -> tuple[list[int], list[str]]:
    """The module's OpCapability operands and OpExtension names, in order, followed among the
    extensions by its OpSourceExtension names (the GLSL extensions it enabled, as "GL_...")."""
    caps: list[int] = []
    exts: list[str] = []
    for op, args in instructions(code):
        if op == _OP_CAPABILITY and args:
            caps.append(args[0])
        elif op in (_OP_EXTENSION, _OP_SOURCE_EXTENSION) and args:
            exts.append(struct.pack(f"<{len(args)}I", *args).split(b"\0", 1)[0].decode("utf-8", "replace"))
    return caps, exts
