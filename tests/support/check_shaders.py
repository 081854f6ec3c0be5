"""Shader sources for the check-shaders tests: a minimal valid body per stage, one with a planted
error, a tree of includes that cannot be had, and the command run without a device."""

from __future__ import annotations

from pathlib import Path

from support import cli

# a minimal valid body per stage; PLANT marks where a test plants an error (line 3 of the body)
HEAD = {
    "vert": "#version 450\nvoid main() {\n    gl_Position = vec4(0.0);\n",
    "tesc": "#version 450\nlayout(vertices = 3) out;\nvoid main() {\n",
    "tese": "#version 450\nlayout(triangles) in;\nvoid main() {\n",
    "geom": "#version 450\nlayout(points) in;\nlayout(points, max_vertices = 1) out;\nvoid main() {\n",
    "frag": "#version 450\nlayout(location = 0) out vec4 c;\nvoid main() {\n    c = vec4(1.0);\n",
    "comp": "#version 450\nlayout(local_size_x = 1) in;\nvoid main() {\n",
    "task": "#version 460\n#extension GL_EXT_mesh_shader : require\nlayout(local_size_x = 1) in;\nvoid main() {\n    EmitMeshTasksEXT(1, 1, 1);\n",
    "mesh": "#version 460\n#extension GL_EXT_mesh_shader : require\nlayout(local_size_x = 1) in;\n"
    "layout(triangles, max_vertices = 3, max_primitives = 1) out;\nvoid main() {\n    SetMeshOutputsEXT(3, 1);\n",
    **{s: "#version 460\n#extension GL_EXT_ray_tracing : require\nvoid main() {\n" for s in ("rgen", "rint", "rahit", "rchit", "rmiss", "rcall")},
}


PLANTED = "    float planted = not_declared_anywhere;\n"


def shader(stage: str, error: bool = False) -> tuple[str, int]:
    """Source of a ``stage`` shader, and the line of its planted error."""
    head = HEAD[stage]
    line = head.count("\n") + 1
    return head + (PLANTED if error else "") + "}\n", line


def check(*args, cwd=None):
    return cli("check-shaders", "--no-device", *map(str, args), cwd=cwd)


def include_tree(root: Path) -> None:
    """Shaders whose includes cannot be had, each its own way, and one that compiles."""
    (root / "inc" / "adir").mkdir(parents=True)
    (root / "inc" / "latin.glsl").write_bytes(b"// caf\xe9\nconst float Y = 1.0;\n")
    (root / "inc" / "abs.glsl").write_text("const float X = 1.0;\n")
    (root / "include").mkdir()
    (root / "include" / "angle.glsl").write_text("const float A = 1.0;\n")  # in an include folder: <angle.glsl> is still not searched
    head = "#version 450\n#extension GL_GOOGLE_include_directive : require\n"
    tail = "layout(location = 0) out vec4 c;\nvoid main() { c = vec4(1.0); }\n"
    for name, directive in {
        "missing": '"missing.glsl"',
        "folder": '"inc/adir"',
        "angle": "<angle.glsl>",
        "absolute": f'"{(root / "inc" / "abs.glsl").as_posix()}"',
        "latin": '"inc/latin.glsl"',
    }.items():
        (root / f"{name}.frag").write_text(f"{head}#include {directive}\n{tail}")
    (root / "fine.frag").write_text(shader("frag")[0])
