"""`vkclouds check-shaders`: the shader-validation step users run in their CI. Each GLSL file
is compiled with glslangValidator, its SPIR-V run through spirv-val and, where a Vulkan device is
present, made into a shader module (and a compute pipeline) with validation layers on, because a
driver can reject SPIR-V that compiles. Results are per file, as ``path:line: error: message``
diagnostics (vkclouds/shadertools.py) or one JSON object."""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from vkclouds.errors import ConfigError, VkcloudsError
from vkclouds.shadertools import Diagnostic, check_input_file, compile_glsl, find_sources, spirv_val, stage_of


@dataclass
class FileResult:
    path: Path
    diagnostics: list[Diagnostic]

    @property
    def ok(self) -> bool:
        return not any(d.severity == "error" for d in self.diagnostics)


@dataclass
class Report:
    files: list[FileResult] = field(default_factory=list)
    device: str | None = None  # the device the driver checks ran on
    note: str | None = None  # why they did not run, if they did not

    @property
    def failed(self) -> list[FileResult]:
        return [f for f in self.files if not f.ok]

    def as_json(self) -> str:
        return json.dumps({
            "passed": len(self.files) - len(self.failed), "failed": len(self.failed), "device": self.device, "note": self.note,
            "files": [{"path": str(f.path), "ok": f.ok, "diagnostics": [d.as_dict() for d in f.diagnostics]} for f in self.files],
        }, indent=2)

    def lines(self) -> list[str]:
        """The diagnostics, then the summary line."""
        out = [str(d) for f in self.files for d in f.diagnostics]
        where = f", driver checks on {self.device}" if self.device else ""
        if self.failed:
            out.append(f"check-shaders: FAIL, {len(self.failed)} of {len(self.files)} shader(s) have errors{where}")
        else:
            out.append(f"check-shaders: OK, all {len(self.files)} shader(s) compile and validate{where}")
        return out


def sources_of(paths) -> list[Path]:
    """The GLSL stage files to check under ``paths``; ConfigError for a path that is missing or
    not a readable file, a file of unknown stage, or nothing to check."""
    for p in paths:
        if not Path(p).exists():
            raise ConfigError(f"check-shaders: {p} does not exist")
        why = check_input_file(Path(p)) if not Path(p).is_dir() else None
        if why:
            raise ConfigError(f"check-shaders: cannot read {p}: {why}")
    sources = find_sources(paths)
    bad_ext = [s for s in sources if not stage_of(s)]
    if bad_ext:
        raise ConfigError(f"check-shaders: cannot tell the stage of {bad_ext[0]} (use .vert .tesc .tese .geom .frag .comp)")
    if not sources:
        raise ConfigError(f"check-shaders: no GLSL shaders (.vert .tesc .tese .geom .frag .comp) under {' '.join(map(str, paths))}")
    return sources


def check_shaders(paths, *, include_dirs=(), defines=(), use_device: bool = True, gpu: str | None = None) -> Report:
    sources = sources_of(paths)
    report = Report()
    ctx = None
    if use_device:
        from vkclouds.gpu import Context
        from vkclouds.gpu.context import ANY

        try:
            # any Vulkan 1.2 device will do (none of the renderer's needs); validation always on
            ctx = Context(validation=True, gpu=gpu, requirements=ANY)
            ctx.log_validation = False  # reported per file instead
            report.device = ctx.device_name
        except VkcloudsError as exc:
            report.note = f"driver checks skipped: {exc}"
    try:
        with tempfile.TemporaryDirectory(prefix="vkclouds-check-") as tmp:
            from vkclouds.progress import progress

            for i, src in progress(list(enumerate(sources)), total=len(sources), desc="shaders", unit="file"):
                report.files.append(FileResult(src, _check_one(src, Path(tmp) / f"{i}.spv", [*include_dirs, src.parent / "include"],
                                                               defines, ctx)))
    finally:
        if ctx is not None:
            ctx.close(check=False)
    return report


def _check_one(src: Path, spv: Path, include_dirs, defines, ctx) -> list[Diagnostic]:
    from vkclouds.gpu.check import driver_check

    diags = compile_glsl(src, spv, include_dirs=include_dirs, defines=defines)
    errors = [d for d in diags if d.severity == "error"]
    if len(errors) > 1:  # glslang's follow-on "Missing entry point" adds nothing
        diags = [d for d in diags if "Missing entry point" not in d.message]
    if not errors:
        diags += spirv_val(spv, str(src))
        errors = [d for d in diags if d.severity == "error"]
    if not errors and ctx is not None:
        diags += [Diagnostic(str(src), 1, "error", msg, "driver") for msg in driver_check(ctx, spv.read_bytes(), str(src))]
    return diags
