#!/usr/bin/env python3
"""Compile every glsl/NAME.STAGE into spirv/NAME.STAGE.spv (glslangValidator -V --target-env vulkan1.2).

First the Frame uniform block of glsl/include/frame.glsl is regenerated from FRAME_MEMBERS in
vkclouds/scene/layouts.py, and the contract includes (glsl/include/*_contract.glsl: structs, push
constants, shared constants, specialisation-constant ids) from vkclouds/scene/contracts.py, so the
GLSL and the host's numpy layouts cannot drift apart.

--check recompiles into a temp dir and fails on any stale, missing or orphaned .spv, then runs
spirv-val on every committed module: the CI step that keeps spirv/ 1:1 with glsl/.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from vkclouds.scene.contracts import CONTRACT_FILES, contract_glsl  # noqa: E402
from vkclouds.scene.layouts import with_frame_block  # noqa: E402
from vkclouds.shadercheck.tools import ToolMissing, compile_tree, spirv_val  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="verify spirv/ matches glsl/ without writing it")
    ap.add_argument("--glsl", type=Path, default=ROOT / "glsl")
    ap.add_argument("--spirv", type=Path, default=ROOT / "spirv")
    args = ap.parse_args(argv)
    try:
        if args.check:
            return check(args.glsl, args.spirv)
        frame = args.glsl / "include" / "frame.glsl"
        text = frame.read_text()
        if with_frame_block(text) != text:
            frame.write_text(with_frame_block(text))
            print(f"regenerated the Frame block of {frame} from FRAME_MEMBERS")
        for name in CONTRACT_FILES:
            path = args.glsl / "include" / name
            if not path.exists() or path.read_text() != contract_glsl(name):
                path.write_text(contract_glsl(name))
                print(f"regenerated {path} from vkclouds/scene/contracts.py")
        diags = compile_tree(args.glsl, args.spirv)
    except ToolMissing as exc:
        print(f"compile_shaders: {exc}", file=sys.stderr)
        return 2
    for d in diags:
        print(d, file=sys.stderr)
    errors = [d for d in diags if d.severity == "error"]
    expected = {
        f"{p.name}.spv" for p in args.glsl.iterdir() if p.is_file() and p.suffix.lstrip(".") in ("vert", "tesc", "tese", "geom", "frag", "comp")
    }
    for orphan in sorted(p for p in args.spirv.glob("*.spv") if p.name not in expected):
        orphan.unlink()
        print(f"removed orphan {orphan}")
    print(f"compiled {len(expected)} shader(s) into {args.spirv}" + (f", {len(errors)} error(s)" if errors else ""))
    return 1 if errors else 0


def check(glsl: Path, spirv: Path) -> int:
    problems = []
    frame = glsl / "include" / "frame.glsl"
    if with_frame_block(frame.read_text()) != frame.read_text():
        problems.append(f"{frame}: the Frame block differs from FRAME_MEMBERS in vkclouds/scene/layouts.py (run tools/compile_shaders.py)")
    for name in CONTRACT_FILES:
        path = glsl / "include" / name
        if not path.exists() or path.read_text() != contract_glsl(name):
            problems.append(f"{path}: differs from vkclouds/scene/contracts.py (run tools/compile_shaders.py)")
    with tempfile.TemporaryDirectory() as tmp:
        fresh = Path(tmp)
        diags = compile_tree(glsl, fresh)
        problems += [str(d) for d in diags if d.severity == "error"]
        want = {p.name: p.read_bytes() for p in fresh.glob("*.spv")}
        have = {p.name: p.read_bytes() for p in spirv.glob("*.spv")} if spirv.is_dir() else {}
        for name in sorted(want):
            if name not in have:
                problems.append(f"{spirv / name}: missing (run tools/compile_shaders.py)")
            elif have[name] != want[name]:
                problems.append(f"{spirv / name}: stale, differs from glsl/{name[:-4]} (run tools/compile_shaders.py)")
        for name in sorted(set(have) - set(want)):
            problems.append(f"{spirv / name}: orphaned, no glsl/{name[:-4]} (delete it)")
    for name in sorted(have):
        problems += [str(d) for d in spirv_val(spirv / name, str(spirv / name))]
    for p in problems:
        print(p, file=sys.stderr)
    print(f"checked {len(have)} SPIR-V module(s): " + ("OK" if not problems else f"{len(problems)} problem(s)"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
