"""GLSL -> SPIR-V with glslangValidator, spirv-val, and diagnostics as ``path:line: error: message``.

Shared by tools/compile_shaders.py (our own build step) and `vkclouds check-shaders` (the
validation step users run in their CI). It runs the external tools; it never imports Vulkan.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

STAGES = ("vert", "tesc", "tese", "geom", "frag", "comp")
TARGET_ENV = "vulkan1.2"
_GLSLANG_MSG = re.compile(r"^(?P<sev>ERROR|WARNING): (?P<file>.+?):(?P<line>\d+): (?P<msg>.*)$")
_GLSLANG_NOLINE = re.compile(r"^(?P<sev>ERROR|WARNING): (?P<msg>.*)$")


@dataclass
class Diagnostic:
    path: str
    line: int
    severity: str  # "error" or "warning"
    message: str
    step: str  # compile | spirv-val | driver | check

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: {self.severity}: {self.message}"

    def as_dict(self) -> dict:
        return asdict(self)


class ToolMissing(RuntimeError):
    pass


def tool(name: str) -> str:
    path = shutil.which(name)
    if not path:
        pkg = {"glslangValidator": "glslang-tools", "spirv-val": "spirv-tools"}.get(name, name)
        raise ToolMissing(f"{name} not found on PATH; apt-get install {pkg}")
    return path


def stage_of(path: Path) -> str | None:
    ext = path.suffix.lstrip(".")
    return ext if ext in STAGES else None


def compile_glsl(src: Path, out: Path, include_dirs=(), defines=()) -> list[Diagnostic]:
    """Compile one GLSL file; return its diagnostics (empty = success, ``out`` written)."""
    cmd = [tool("glslangValidator"), "-V", "--target-env", TARGET_ENV, "-S", stage_of(src) or "", "-o", str(out)]
    for inc in include_dirs:
        cmd.append(f"-I{inc}")
    for d in defines:
        cmd.append(f"-D{d}")
    cmd.append(str(src))
    proc = subprocess.run(cmd, capture_output=True, text=True)
    diags = _parse_glslang(proc.stdout + proc.stderr, src)
    if proc.returncode != 0 and not any(d.severity == "error" for d in diags):
        text = (proc.stdout + proc.stderr).strip().splitlines()
        diags.append(Diagnostic(str(src), 1, "error", text[-1] if text else f"glslangValidator exit {proc.returncode}", "compile"))
    if proc.returncode != 0 and out.exists():
        out.unlink()
    return diags


def _parse_glslang(text: str, src: Path) -> list[Diagnostic]:
    diags = []
    for raw in text.splitlines():
        line = raw.strip()
        m = _GLSLANG_MSG.match(line)
        if m:
            file = m["file"]
            # glslang names the main file as given and included files by their resolved path
            path = str(src) if Path(file).name == src.name and not Path(file).is_absolute() else file
            diags.append(Diagnostic(path, int(m["line"]), m["sev"].lower(), m["msg"].strip(), "compile"))
            continue
        m = _GLSLANG_NOLINE.match(line)
        if m and "compilation errors" not in m["msg"] and "compilation terminated" not in m["msg"]:
            msg = m["msg"].strip()
            if msg.startswith(str(src)) or not msg:
                continue
            diags.append(Diagnostic(str(src), 1, m["sev"].lower(), msg, "compile"))
    return diags


def spirv_val(spv: Path, label: str) -> list[Diagnostic]:
    proc = subprocess.run([tool("spirv-val"), "--target-env", TARGET_ENV, str(spv)], capture_output=True, text=True)
    if proc.returncode == 0:
        return []
    text = " ".join((proc.stdout + proc.stderr).split())
    text = re.sub(r"^error: line \d+: ", "", text)
    return [Diagnostic(label, 1, "error", f"spirv-val: {text}", "spirv-val")]


def find_sources(paths, recursive: bool = True) -> list[Path]:
    """GLSL stage files among ``paths`` (files or folders); folders named 'include' are skipped."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            it = p.rglob("*") if recursive else p.iterdir()
            out.extend(f for f in sorted(it) if f.is_file() and stage_of(f) and "include" not in f.relative_to(p).parts[:-1])
        else:
            out.append(p)
    return out


def compile_tree(glsl_dir: Path, out_dir: Path) -> list[Diagnostic]:
    """Compile every ``glsl/NAME.STAGE`` into ``out_dir/NAME.STAGE.spv`` (includes from glsl/include)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    diags: list[Diagnostic] = []
    for src in find_sources([glsl_dir], recursive=False):
        target = out_dir / f"{src.name}.spv"
        with tempfile.TemporaryDirectory() as tmp:
            tmp_out = Path(tmp) / target.name
            d = compile_glsl(src, tmp_out, include_dirs=[glsl_dir / "include"])
            diags += d
            if not any(x.severity == "error" for x in d):
                diags += spirv_val(tmp_out, str(src))
                shutil.copyfile(tmp_out, target)
    return diags
