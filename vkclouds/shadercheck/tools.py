"""GLSL -> SPIR-V with glslangValidator, spirv-val, and diagnostics as ``path:line: error: message``.

Shared by tools/compile_shaders.py (our own build step) and `vkclouds check-shaders` (the
validation step users run in their CI). It runs the external tools; it never imports Vulkan.
"""

from __future__ import annotations

import contextlib
import os
import re
import resource
import shutil
import stat
import struct
import subprocess
import tempfile
import threading
from dataclasses import asdict, dataclass
from pathlib import Path

from vkclouds.errors import ToolMissing
from vkclouds.shadercheck.toolchain import Glslang, spirv_val_command
from vkclouds.spirv_reflect import instructions

# every stage glslang knows, by file extension (glslangValidator's -S names)
GRAPHICS_STAGES = ("vert", "tesc", "tese", "geom", "frag")
MESH_STAGES = ("task", "mesh")
RAY_STAGES = ("rgen", "rint", "rahit", "rchit", "rmiss", "rcall")
STAGES = (*GRAPHICS_STAGES, "comp", *MESH_STAGES, *RAY_STAGES)
INCLUDE_EXTS = (".glsl", ".h", ".inc", ".glslh", ".hlsli")  # included by others, not checked alone
TARGET_ENVS = ("vulkan1.0", "vulkan1.1", "vulkan1.2", "vulkan1.3")
TARGET_ENV = "vulkan1.2"
# (glslang 14 and later add the column with --error-column: file:line:column:)
_GLSLANG_MSG = re.compile(r"^(?P<sev>ERROR|WARNING): (?P<file>.+?):(?P<line>\d+):(?:(?P<col>\d+):)? (?P<msg>.*)$")
_GLSLANG_NOLINE = re.compile(r"^(?P<sev>ERROR|WARNING): (?P<msg>.*)$")


def printable(text: str) -> str:
    """``text`` with control characters escaped (a file named with a newline stays on the
    diagnostic's one line)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


@dataclass
class Diagnostic:
    path: str
    line: int
    severity: str  # "error" or "warning"
    message: str
    step: str  # compile | spirv-val | link | driver | check
    column: int = 0  # 0: glslang gave none

    def __str__(self) -> str:
        where = f"{self.line}:{self.column}" if self.column else f"{self.line}"
        return f"{printable(self.path)}:{where}: {self.severity}: {printable(self.message)}"

    def as_dict(self) -> dict:
        return asdict(self)


TOOL_TIMEOUT_S = 60.0  # one glslangValidator or spirv-val run; big shaders take well under a second
TOOL_MEMORY = 1 << 30  # address-space limit of a tool run: an #include cycle without guards grows without end


@dataclass
class ToolRun:
    returncode: int
    output: str  # stdout + stderr, decoded leniently (a shader may hold any bytes)
    failure: str | None = None  # why the run did not finish normally, in words


class ToolsStopped(Exception):
    """stop_tools() was called: a run in a worker thread ends at once (check-shaders on Ctrl-C)."""


_RUNNING: set[subprocess.Popen] = set()
_RUNNING_LOCK = threading.Lock()
_STOPPING = threading.Event()


def stop_tools() -> None:
    """Kill every tool run in progress and refuse new ones until tools_may_run(): what an
    interrupted check-shaders does so that its worker threads end within a second."""
    with _RUNNING_LOCK:
        _STOPPING.set()
        for proc in _RUNNING:
            with contextlib.suppress(OSError):
                proc.kill()


def tools_may_run() -> None:
    _STOPPING.clear()


def run_tool(cmd: list[str], timeout_s: float = TOOL_TIMEOUT_S, env: dict | None = None) -> ToolRun:
    """Run an external tool with a time and memory bound; never raises for what the tool does
    (ToolsStopped once stop_tools() is called)."""
    # the memory limit is set on the child right after it starts (resource.prlimit) rather than
    # in a preexec_fn, which would rule out posix_spawn: a fork of this process per tool run costs
    # a check-shaders run of hundreds of files more than the checks themselves
    with _RUNNING_LOCK:
        if _STOPPING.is_set():
            raise ToolsStopped()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, env=env)
        _RUNNING.add(proc)
    try:
        return _wait_tool(proc, cmd, timeout_s)
    finally:
        with _RUNNING_LOCK:
            _RUNNING.discard(proc)
        if _STOPPING.is_set():
            raise ToolsStopped()


def _wait_tool(proc: subprocess.Popen, cmd: list[str], timeout_s: float) -> ToolRun:
    try:
        resource.prlimit(proc.pid, resource.RLIMIT_AS, (TOOL_MEMORY, TOOL_MEMORY))
    except (OSError, ValueError):  # it has already exited, or the platform has no prlimit
        pass
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        stdout, stderr = proc.communicate()
        out = (stdout or b"") + (stderr or b"")
        return ToolRun(
            -1,
            out.decode("utf-8", "replace"),
            f"{Path(cmd[0]).name} did not finish within {timeout_s:.0f} s (an #include cycle without include guards?)",
        )
    out = (stdout + stderr).decode("utf-8", "replace")
    failure = None
    if proc.returncode < 0 or "bad_alloc" in out or "out of memory" in out.lower():
        failure = f"{Path(cmd[0]).name} ran out of memory or crashed (exit {proc.returncode}; an #include cycle without include guards?)"
    return ToolRun(proc.returncode, out, failure)


def check_input_file(path: Path) -> str | None:
    """Why ``path`` cannot be read as a shader source (None if it can): a FIFO would block."""
    try:
        st = os.stat(path)
    except OSError as exc:
        return exc.strerror or str(exc)
    if stat.S_ISDIR(st.st_mode):
        return "it is a directory"
    if not stat.S_ISREG(st.st_mode):
        return "it is not a regular file (a FIFO or device would block)"
    return None


def tool(name: str) -> str:
    path = shutil.which(name)
    if not path:
        pkg = {"glslangValidator": "glslang-tools", "spirv-val": "spirv-tools"}.get(name, name)
        raise ToolMissing(f"{name} not found on PATH; apt-get install {pkg}")
    return path


# the short suffixes engines give GLSL stages (foo.vs, foo.fs.glsl): a file with one is a shader
# only where it has a #version line (a .fs may be F#, a .vs a Visual Studio file)
STAGE_SUFFIXES = {"vs": "vert", "vsh": "vert", "fs": "frag", "fsh": "frag", "gs": "geom", "gsh": "geom", "tcs": "tesc", "tes": "tese"}

# the words a stem may carry for its stage (vert_shader.vert, foo_vs.vert, foo_ps.frag): files of
# one folder whose stems differ only by them form one program (stage_word_stem)
STAGE_WORDS = {
    "vert": {"vert", "vertex", "vs", "vsh"},
    "frag": {"frag", "fragment", "fs", "fsh", "ps", "pixel"},
    "geom": {"geom", "geometry", "gs"},
    "tesc": {"tesc", "tcs", "hs", "hull", "control"},
    "tese": {"tese", "tes", "ds", "domain", "eval", "evaluation"},
    "task": {"task", "amp", "amplification", "as"},
    "mesh": {"mesh", "ms"},
}


def _has_version_line(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return _VERSION_LINE.search(f.read(4096)) is not None
    except OSError:
        return False


def stage_of(path: Path) -> str | None:
    """The stage of ``NAME.STAGE`` or ``NAME.STAGE.glsl``, or of a short suffix (``NAME.vs``,
    ``NAME.fs.glsl``: STAGE_SUFFIXES) on a file with a #version line; None for anything else."""
    ext = path.suffix.lstrip(".")
    if ext == "glsl":
        ext = Path(path.stem).suffix.lstrip(".")
    if ext in STAGES:
        return ext
    if ext.lower() in STAGE_SUFFIXES and _has_version_line(path):
        return STAGE_SUFFIXES[ext.lower()]
    return None


def program_stem(path: Path) -> str:
    """``cube`` for cube.vert and cube.vert.glsl: files of one folder with the same stem form one
    program."""
    name = path.name
    if name.endswith(".glsl"):
        name = name[:-5]
    return name.rsplit(".", 1)[0]


_WORD_SPLIT = re.compile(r"([._-])")


def stage_word_stem(stem: str, stage: str) -> str:
    """``stem`` without the one word that names its file's ``stage`` (STAGE_WORDS), at its end or
    else at its start: ``shader`` for vert_shader (a vertex stage) and frag_shader (a fragment
    one), ``foo`` for foo_vs and foo_ps. The stem itself where no such word is there, or where it
    is the whole stem."""
    parts = _WORD_SPLIT.split(stem)  # words at the even places, separators between them
    words = STAGE_WORDS.get(stage, set())
    for at in (len(parts) - 1, 0):
        if len(parts) > 1 and parts[at].lower() in words:
            rest = parts[: at - 1] if at else parts[2:]
            return "".join(rest)
    return stem


def is_include(path: Path) -> bool:
    return path.suffix in INCLUDE_EXTS and stage_of(path) is None


_VERSION_LINE = re.compile(rb"^[ \t]*#[ \t]*version\b[^\n]*\n", re.M)
INCLUDE_EXTENSION = b"GL_GOOGLE_include_directive"


def front_end_text(data: bytes, include_directive: bool, preamble: str) -> bytes | None:
    """The source as the project's build front end sees it, or None where that is the file as it
    is: with ``include_directive`` (glslc's behaviour) GL_GOOGLE_include_directive enabled for a
    file that includes without asking for it, and ``preamble`` (lines a build system prepends),
    both after the #version line, followed by a #line that keeps every original line's number."""
    needs_ext = include_directive and b"#include" in data and INCLUDE_EXTENSION not in data
    if not needs_ext and not preamble:
        return None
    m = _VERSION_LINE.search(data)
    pos = m.end() if m else 0
    after = data.count(b"\n", 0, pos) + 1  # the number of the first line after #version
    inject = b"#extension GL_GOOGLE_include_directive : enable\n" if needs_ext else b""
    if preamble:
        inject += preamble.encode() + (b"" if preamble.endswith("\n") else b"\n")
    return data[:pos] + inject + f"#line {after}\n".encode() + data[pos:]


def compile_glsl(
    src: Path,
    out: Path,
    include_dirs=(),
    defines=(),
    target_env: str = TARGET_ENV,
    stage: str | None = None,
    *,
    include_directive: bool = True,
    preamble: str = "",
    toolchain: str = "system",
    debug_info: bool = True,
) -> list[Diagnostic]:
    """Compile one GLSL file; return its diagnostics (empty = success, ``out`` written). The
    front end follows front_end_text(): the text it changes is compiled from a copy beside
    ``out`` (its folder first among the include dirs), diagnostics mapped back to ``src``;
    ``toolchain`` "cmeel" compiles with glslang 13 in this process (shadercheck/toolchain.py)."""
    why = check_input_file(src)
    if why:
        return [Diagnostic(str(src), 1, "error", f"cannot read it: {why}", "compile")]
    compiled, dirs = src, list(include_dirs)
    try:
        data = src.read_bytes()
        text = front_end_text(data, include_directive, preamble)
    except OSError as exc:
        return [Diagnostic(str(src), 1, "error", f"cannot read it: {exc.strerror or exc}", "compile")]
    if toolchain == "cmeel":
        diags = _compile_in_process(src, out, text if text is not None else data, dirs, defines, target_env, stage or stage_of(src) or "")
        return explain_includes(diags, include_dirs)
    if text is not None:
        compiled = out.with_name(f"{out.stem}-{src.name}")
        compiled.write_bytes(text)
        dirs = [str(src.parent), *dirs]  # the copy's includes resolve as the original's
    run = run_tool(_glslang_command(compiled, out, dirs, defines, target_env, stage or stage_of(src) or "", debug_info))
    diags = _glslang_diagnostics(run, src, compiled, include_dirs)
    if run.returncode != 0 and not any(d.severity == "error" for d in diags):
        text_lines = run.output.strip().splitlines()
        diags.append(Diagnostic(str(src), 1, "error", text_lines[-1] if text_lines else f"glslangValidator exit {run.returncode}", "compile"))
    if run.returncode != 0 and out.exists():
        out.unlink()
    if compiled is not src:
        compiled.unlink(missing_ok=True)
    return diags


def _glslang_command(compiled: Path, out: Path, dirs, defines, target_env: str, stage: str, debug_info: bool) -> list[str]:
    """glslangValidator's command line for one file."""
    # -g: OpLine debug info, so spirv-val's and the driver's findings map back to GLSL lines
    cmd = [tool("glslangValidator"), "-V", *(["-g"] if debug_info else []), "--target-env", target_env, "-S", stage, "-o", str(out)]
    cmd += [f"-I{inc}" for inc in dirs]
    cmd += [f"-U{d[1:]}" if d.startswith("!") else f"-D{d}" for d in defines]  # "!NAME": a variant that leaves NAME undefined
    cmd.append(str(compiled))
    return cmd


def _glslang_diagnostics(run, src: Path, compiled: Path, include_dirs) -> list[Diagnostic]:
    """What a glslangValidator run over ``compiled`` (``src``, or its front-end copy) says, in
    ``src``'s terms."""
    folder = scan_includes(src, include_dirs).folder if run.failure and _has_include(src) else None
    if folder:  # glslangValidator opens a folder it is told to include, and aborts
        where, line, name = folder
        _, why = find_include(name, where, include_dirs)
        return [Diagnostic(str(where), line, "error", f"'#include' : {_NOT_PROCESSED}{name} ({why})", "compile")]
    if run.failure:
        failure = run.failure
        if not _has_include(src):  # the hint fits only a file that includes others
            failure = failure.replace(" (an #include cycle without include guards?)", "").replace("; an #include cycle without include guards?", "")
        return [Diagnostic(str(src), 1, "error", failure, "compile")]
    diags = _parse_glslang(run.output, compiled)
    for d in diags:
        if d.path == str(compiled):
            d.path = str(src)
        elif not os.path.isabs(d.path):
            d.path = os.path.normpath(d.path)  # an include found through the copy's -I of src's folder
        d.message = d.message.replace(f"included from {printable(compiled.name)}", f"included from {printable(src.name)}")
    explain_includes(diags, include_dirs)
    return diags


def _compile_in_process(src: Path, out: Path, code: bytes, include_dirs, defines, target_env: str, stage: str) -> list[Diagnostic]:
    """glslang as a library: -D NAME=VALUE / -U NAME as the preamble glslangValidator makes of them."""
    lines = []
    for d in defines:
        if d.startswith("!"):
            lines.append(f"#undef {d[1:]}\n")
        else:
            name, _, value = d.partition("=")
            lines.append(f"#define {name} {value}\n" if value else f"#define {name}\n")
    spirv, log = Glslang.get().compile(code, str(src), stage, target_env, include_dirs, "".join(lines), find_include)
    diags = _parse_glslang(log, src)
    if spirv is None and not any(d.severity == "error" for d in diags):
        tail = log.strip().splitlines()
        diags.append(Diagnostic(str(src), 1, "error", tail[-1] if tail else "glslang failed", "compile"))
    if spirv is not None and not any(d.severity == "error" for d in diags):
        out.write_bytes(spirv)
    return diags


def _has_include(src: Path) -> bool:
    try:
        with open(src, "rb") as f:
            return any(b"#include" in chunk for chunk in iter(lambda: f.read(1 << 20), b""))
    except OSError:
        return True


def _parse_glslang(text: str, src: Path) -> list[Diagnostic]:
    diags = []
    name = str(src)
    if not name.isprintable():  # a name with a line break would split glslang's lines
        text = text.replace(name, "\0")
    for raw in text.splitlines():
        line = raw.strip()
        m = _GLSLANG_MSG.match(line)
        if m:
            file = m["file"]
            # glslang names the main file as given and included files by their resolved path
            main = file in ("\0", name) or (Path(file).name == src.name and not Path(file).is_absolute())
            msg = m["msg"].strip()
            if not main:  # as compilers do: the shader the included file was checked for
                msg = f"{msg} (in a file included from {printable(src.name)})"
            diags.append(Diagnostic(name if main else file, int(m["line"]), m["sev"].lower(), msg, "compile", int(m["col"] or 0)))
            continue
        m = _GLSLANG_NOLINE.match(line)
        if m and "compilation errors" not in m["msg"] and "compilation terminated" not in m["msg"]:
            msg = m["msg"].strip()
            if msg.startswith((name, "\0")) or not msg:
                continue
            diags.append(Diagnostic(str(src), 1, m["sev"].lower(), msg, "compile"))
    return diags


# spirv-val's layout flags, and what in a shader's source asks for each (the device features they
# stand for: scalarBlockLayout, uniformBufferStandardLayout; relaxed block layout is Vulkan 1.1's)
LAYOUT_FLAGS = {
    "--scalar-block-layout": re.compile(rb"GL_EXT_scalar_block_layout"),
    "--uniform-buffer-standard-layout": re.compile(rb"layout\s*\([^)]*\bstd430\b[^)]*\)\s*uniform\b"),
}
VAL_FLAGS = (
    "--scalar-block-layout",
    "--uniform-buffer-standard-layout",
    "--relax-block-layout",
    "--skip-block-layout",
    "--workgroup-scalar-block-layout",
)


def layout_flags(texts) -> list[str]:
    """The spirv-val flags the sources (a file and what it includes) ask for."""
    return [flag for flag, pat in LAYOUT_FLAGS.items() if any(pat.search(t) for t in texts)]


def spirv_val(
    spv: Path, label: str, target_env: str = TARGET_ENV, flags=(), toolchain: str = "system", source: bytes | None = None
) -> list[Diagnostic]:
    """spirv-val's verdict on ``spv`` (compiled from ``label``, whose text is ``source``), at the
    GLSL line it concerns where that can be found (spirv_line())."""
    exe, env = spirv_val_command() if toolchain == "cmeel" else (tool("spirv-val"), None)
    run = run_tool([exe, "--target-env", target_env, *flags, str(spv)], env=env)
    if run.returncode == 0:
        return []
    raw = run.failure or run.output
    m = re.match(r"\s*error: line (\d+): ", raw)
    path, line = label, 1
    if m and not run.failure:
        try:
            found = spirv_line(spv.read_bytes(), int(m.group(1)), raw, source, label)
        except (OSError, ValueError):
            found = None
        if found:
            path, line = found
    text = " ".join(raw.split())
    text = re.sub(r"^error: line \d+: ", "", text)
    return [Diagnostic(path, line, "error", f"spirv-val: {text}", "spirv-val")]


_OP_STRING, _OP_LINE, _OP_NO_LINE, _OP_FUNCTION_END, _OP_NAME = 7, 8, 317, 56, 5


def spirv_line(code: bytes, index: int, message: str, source: bytes | None, label: str) -> tuple[str, int] | None:
    """(file, line) of the GLSL behind instruction ``index`` (1-based, as spirv-val counts them):
    the OpLine in force there (a module compiled with debug info), else the line of the source
    that declares the name spirv-val's disassembly of the instruction shows (``%U = OpTypeStruct``:
    the block ``U``); None where neither is found."""
    strings: dict[int, str] = {}
    names: dict[int, str] = {}
    current = None
    for i, (op, args) in enumerate(instructions(code), start=1):
        if op == _OP_STRING and args:
            strings[args[0]] = _spirv_text(args[1:])
        elif op == _OP_NAME and args:
            names[args[0]] = _spirv_text(args[1:])
        elif op == _OP_LINE and len(args) >= 2:
            current = (args[0], args[1])
        elif op in (_OP_NO_LINE, _OP_FUNCTION_END):
            current = None
        if i == index:
            if current is not None:
                file = strings.get(current[0], label)
                return (label if Path(file).name == Path(label).name else file), current[1]
            break
    shown = re.search(r"%([A-Za-z_][A-Za-z0-9_]*)\s*=", message) or re.search(r"%([A-Za-z_][A-Za-z0-9_]*)", message.split("\n", 1)[-1])
    if shown and source:
        name = shown.group(1)
        for n, text in enumerate(source.decode("utf-8", "replace").splitlines(), start=1):
            code_part = text.split("//", 1)[0]
            if re.search(rf"\b{re.escape(name)}\b", code_part) and not code_part.lstrip().startswith("#"):
                return label, n
    return None


def _spirv_text(words) -> str:
    return struct.pack(f"<{len(words)}I", *words).split(b"\0", 1)[0].decode("utf-8", "replace")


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
            d = compile_glsl(src, tmp_out, include_dirs=[glsl_dir / "include"], debug_info=False)  # the package's SPIR-V: no debug info
            diags += d
            if not any(x.severity == "error" for x in d):
                diags += spirv_val(tmp_out, str(src))
                shutil.copyfile(tmp_out, target)
    return diags


_INCLUDE = re.compile(rb'^[ \t]*#[ \t]*include[ \t]*([<"])([^>"\r\n]+)[>"]', re.M)
_BLANK = rb"(?:\s|//[^\n]*\n|/\*.*?\*/)*"
# an include guard the preprocessor honours: #pragma once, or the file opening with #ifndef X / #define X
_GUARD = re.compile(rb"\A" + _BLANK + rb"#[ \t]*(?:pragma[ \t]+once\b|ifndef[ \t]+(\w+)[ \t]*\r?\n" + _BLANK + rb"#[ \t]*define[ \t]+\1\b)", re.S)


def guarded(data: bytes) -> bool:
    """Whether a file's text is wrapped in an include guard (or says #pragma once): including it
    again, even from itself, expands to nothing, so a cycle through it ends there."""
    return _GUARD.match(data) is not None


@dataclass
class Includes:
    """What a source includes, transitively: the files found (resolved), the first cycle (the
    chain of files, and the including file and line that closes it), the first include not
    found (file, line, name) and the first that names a folder (file, line, name)."""

    files: list
    cycle: tuple | None = None  # (chain of paths, path, line)
    missing: tuple | None = None  # (path, line, name)
    folder: tuple | None = None  # (path, line, name)


ABSOLUTE_INCLUDE = "an absolute path: glslang searches only the including file's folder and the include folders (-I)"
ANGLE_INCLUDE = "an <angle> include: glslangValidator searches no folder for those; write it in quotes"


def find_include(name: str, including: Path, include_dirs=(), angle: bool = False) -> tuple[Path | None, str]:
    """Where an ``#include "name"`` resolves, as glslangValidator resolves it and as the
    in-process toolchain's callback does: the including file's folder, then the include folders,
    in order; the first that holds the name wins, and a folder there stops the search
    (glslangValidator would open it and crash). An ``#include <name>`` (``angle``) resolves
    nowhere: glslangValidator has no search for those. (file, "") or (None, why not)."""
    if angle:
        return None, ANGLE_INCLUDE
    if os.path.isabs(name):
        return None, ABSOLUTE_INCLUDE
    bases = (including.parent, *map(Path, include_dirs))
    for base in bases:
        cand = base / name
        if cand.is_dir():
            return None, f"{printable(str(cand))} is a folder, not a file"
        if cand.is_file():
            return cand, ""
    return None, "no such file in " + ", ".join(printable(str(b)) for b in dict.fromkeys(bases))


_NOT_PROCESSED = "Could not process include directive for header name: "


def explain_includes(diags: list, include_dirs=()) -> list:
    """glslang says only "Could not process include directive for header name: X": add why (no
    such file, a folder, an absolute path, an <angle> include), found as find_include() finds it
    from the including file (the diagnostic's) and its line."""
    for d in diags:
        at = d.message.find(_NOT_PROCESSED)
        if at < 0:
            continue
        name = d.message[at + len(_NOT_PROCESSED) :].strip()
        including = Path(d.path)
        _, why = find_include(name, including, include_dirs, _angle_at(including, d.line, name))
        if why:
            d.message += f" ({why})"
    return diags


def _angle_at(path: Path, line: int, name: str) -> bool:
    """Whether line ``line`` of ``path`` includes ``name`` as ``<name>``."""
    try:
        with open(path, "rb") as f:
            for i, text in enumerate(f, 1):
                if i == line:
                    m = _INCLUDE.match(text)
                    return bool(m) and m.group(1) == b"<" and m.group(2).decode("utf-8", "replace").strip() == name
    except OSError:
        pass
    return False


def scan_includes(src: Path, include_dirs=()) -> Includes:
    """Follow ``#include`` lines as glslang's GL_GOOGLE_include_directive does (find_include()):
    an include inside an ``#if`` counts too (a cache key that covers too much only costs a
    re-check), and a cycle is one only where the file it returns to has no include guard
    (guarded()), as the preprocessor would find."""
    seen: dict[Path, None] = {}
    out = Includes([])

    texts: dict[Path, bytes] = {}

    def walk(path: Path, chain: list) -> None:
        try:
            data = texts[path] = path.read_bytes()
        except OSError:
            return
        for m in _INCLUDE.finditer(data):
            name = m.group(2).decode("utf-8", "replace").strip()
            line = data.count(b"\n", 0, m.start()) + 1
            found, why = find_include(name, path, include_dirs, m.group(1) == b"<")
            if found is None:
                if out.missing is None:
                    out.missing = (path, line, name)
                if out.folder is None and why.endswith("a folder, not a file"):
                    out.folder = (path, line, name)
                continue
            found = found.resolve()
            if found in chain:
                # a guarded file expands to nothing the second time: the preprocessor ends the cycle
                if out.cycle is None and not guarded(texts.get(found, b"")):
                    out.cycle = ([*chain[chain.index(found) :], found], path, line)
                continue
            if found not in seen:
                seen[found] = None
                walk(found, [*chain, found])

    walk(src, [src.resolve()])
    out.files = list(seen)
    return out
