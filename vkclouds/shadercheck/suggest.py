"""`check-shaders --suggest-programs`: the programs a folder's stage files could form, read from
their reflected interfaces, proposed as a ``[programs]`` block to paste into check-shaders.toml.

Every stage file is compiled (no device). A chain is proposed where each stage's user-defined
outputs are exactly the next stage's inputs: the same locations, components and types (an
array's length is part of its type). Only chains that take in a file no program holds yet are
proposed; a stage already in a program (a pass-through vertex stage shared by several fragment
stages, say) may start several of them. Nothing is linked from a guess: the block is printed,
and the user keeps what is right.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from vkclouds.shadercheck.check import CheckConfig, Report, check_shaders, program_groups
from vkclouds.shadercheck.tools import program_stem
from vkclouds.spirv_reflect import interface

# the stages each stage hands its outputs to, in a graphics or mesh program (a task stage hands
# a payload to its mesh stage, not locations: it is left out of the proposals)
NEXT = {"vert": ("tesc", "geom", "frag"), "tesc": ("tese",), "tese": ("geom", "frag"), "geom": ("frag",), "mesh": ("frag",)}
STARTS = ("vert", "mesh")


@dataclass
class Suggestion:
    chains: list = field(default_factory=list)  # lists of stage files, in pipeline order
    alone: list = field(default_factory=list)  # stage files in no program that no chain takes in
    broken: list = field(default_factory=list)  # stage files that do not compile (not read)
    report: Report | None = None


def _face(spirv: bytes) -> tuple[frozenset, frozenset]:
    """The user-defined inputs and outputs of a module, as (location, component, type) sets."""
    _, ins, outs = interface(spirv)
    return frozenset((v.location, v.component, v.type) for v in ins), frozenset((v.location, v.component, v.type) for v in outs)


def _chains(start: Path, stages: dict, faces: dict, folder_files: list) -> list[list[Path]]:
    """Every chain from ``start`` to a fragment stage whose every hand-over matches exactly (a
    tessellation control stage only with an evaluation one)."""
    out = []

    def walk(chain: list[Path]) -> None:
        last = chain[-1]
        if stages[last] == "frag":
            kinds = [stages[p] for p in chain]
            if ("tesc" in kinds) == ("tese" in kinds):
                out.append(list(chain))
            return
        for nxt in folder_files:
            if stages[nxt] in NEXT.get(stages[last], ()) and nxt not in chain and faces[last][1] == faces[nxt][0]:
                walk([*chain, nxt])

    walk([start])
    return out


def suggest_programs(paths, *, config: CheckConfig | None = None, **check_options) -> Suggestion:
    """Compile the stage files under ``paths`` (as check-shaders does, without a device) and
    propose the chains that take in the files no program holds (module docstring)."""
    cfg = config or CheckConfig()
    report = check_shaders(paths, config=cfg, use_device=False, progress=False, **check_options)
    spirv: dict[Path, bytes] = {}
    stages: dict[Path, str] = {}
    for j in report.jobs:
        stages[j.path] = j.stage
        if j.spirv and j.path not in spirv:  # the first variant that compiles speaks for the file
            spirv[j.path] = j.spirv
    held = {j.path for group in program_groups(report.jobs, cfg) if len(group) > 1 for per in group.values() for j in per.values()}
    graphics = [p for p, st in stages.items() if st in (*NEXT, "frag")]
    out = Suggestion(report=report, broken=sorted(p for p in graphics if p not in spirv))
    faces = {p: _face(spirv[p]) for p in graphics if p in spirv}
    by_folder: dict[Path, list[Path]] = {}
    for p in faces:
        by_folder.setdefault(p.parent.resolve(), []).append(p)
    taken: set[Path] = set()
    for files in by_folder.values():
        files.sort()
        for start in (p for p in files if stages[p] in STARTS):
            for chain in _chains(start, stages, faces, files):
                if any(p not in held for p in chain):
                    out.chains.append(chain)
                    taken.update(chain)
    out.alone = sorted(p for p in faces if p not in held and p not in taken)
    return out


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def programs_block(s: Suggestion, config: CheckConfig | None = None, cwd: Path | None = None) -> str:
    """The proposals as a ``[programs]`` block: names from the stems, files relative to the
    config's folder (or the working directory, where a new check-shaders.toml would go)."""
    root = (config.root if config and config.root else (cwd or Path.cwd())).resolve()

    def rel(p: Path) -> str:
        return Path(os.path.relpath(p.resolve(), root)).as_posix()

    lines = [
        "# check-shaders --suggest-programs: chains whose outputs are exactly the next stage's inputs",
        "# (location, component, type); paste the ones that are right into check-shaders.toml",
        "[programs]",
    ]
    names: set[str] = set()
    for chain in s.chains:
        folder = Path(rel(chain[0])).parent.as_posix()
        name = "+".join(program_stem(p) for p in chain)
        name = name if folder == "." else f"{folder}/{name}"
        while name in names:
            name += "'"
        names.add(name)
        lines.append(f"{_toml_string(name)} = [{', '.join(_toml_string(rel(p)) for p in chain)}]")
    if not s.chains:
        lines.append("# (no chain: no stage file in no program has a matching neighbour)")
    lines += [f"# {rel(p)}: no stage's outputs match its inputs, nor its outputs another's" for p in s.alone]
    lines += [f"# {rel(p)}: does not compile, not read (check-shaders says why)" for p in s.broken]
    return "\n".join(lines) + "\n"
