"""HLSL and Slang in check-shaders (the ``slang`` extra): the Slang compiler of the PyPI
``slangpy`` wheel (its ``libslang-compiler`` shared library), called through its C interface,
one compile request a file and entry point, in child processes (MAX_CHILDREN at most): the compiler
can crash on a file (slangpy 0.43.1 does on SaschaWillems' computecullandlod/cull.comp), and a
crash then kills the child, not the run. The file gets one error naming the crash, and a fresh
child takes the next request; a request with no answer in SLANG_TIMEOUT_S is killed likewise.
(For tests, $VKCLOUDS_SLANG_CRASH_ON makes the child crash on a request naming that text.)

Entry points and stages come from ``[shader("...")]`` attributes, or, for a file without them,
from its stage suffix (``shadow.vert`` under ``language = "hlsl"``, ``blur.frag.hlsl``,
``sky_ps.hlsl``) with ``main``. Messages are Slang's own, at the line of the file they name.
Slang writes ``OpSource Slang`` (11), which spirv-val 2023.5 and the validation layer of Debian's
Vulkan SDK (1.3.239) do not know yet: the module checked says Unknown (0) there (debug metadata
only), nothing else changed.
"""

from __future__ import annotations

import ctypes as C
import importlib.util
import os
import re
import signal
import struct
import subprocess
import sys
import threading
from pathlib import Path

from vkclouds.errors import ExtraMissing
from vkclouds.shadercheck.ipc import receive, send
from vkclouds.shadercheck.tools import STAGE_SUFFIXES, STAGE_WORDS, STAGES, Diagnostic

LANGUAGES = ("glsl", "hlsl", "slang")
NEED = "HLSL and Slang need the Slang compiler, from slangpy, which is not installed: pip install 'vkclouds[slang]'"

# our stage names -> Slang's, and the names [shader("...")] takes -> ours
SLANG_STAGES = {
    "vert": "vertex",
    "tesc": "hull",
    "tese": "domain",
    "geom": "geometry",
    "frag": "fragment",
    "comp": "compute",
    "task": "amplification",
    "mesh": "mesh",
    "rgen": "raygeneration",
    "rint": "intersection",
    "rahit": "anyhit",
    "rchit": "closesthit",
    "rmiss": "miss",
    "rcall": "callable",
}
ATTRIBUTE_STAGES = {v: k for k, v in SLANG_STAGES.items()} | {"pixel": "frag"}
PROFILES = {"vulkan1.0": "spirv_1_0", "vulkan1.1": "spirv_1_3", "vulkan1.2": "spirv_1_5", "vulkan1.3": "spirv_1_6"}

# [shader("vertex")] (and any other attributes) before a function: its return type and name
_ENTRY = re.compile(r"\[\s*shader\s*\(\s*\"(\w+)\"\s*\)\s*\]\s*(?:\[[^\]]*\]\s*)*[\w<>:,\s]*?\b(\w+)\s*\(", re.S)
_COMMENTS = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def language_of(path: Path, configured: str | None = None) -> str:
    """``slang`` for .slang, ``hlsl`` for .hlsl, else the config's language for the file (glsl)."""
    ext = path.suffix.lower()
    if ext == ".slang":
        return "slang"
    if ext == ".hlsl":
        return "hlsl"
    return configured or "glsl"


def suffix_stage(path: Path) -> str | None:
    """The stage a file's name gives: ``NAME.STAGE`` or ``NAME.STAGE.hlsl`` / ``.slang``, a short
    suffix (``NAME.vs.hlsl``), or a stage word at the end of the stem (``sky_ps.hlsl``)."""
    name = path.name
    stem = name[: -len(path.suffix)] if path.suffix.lower() in (".hlsl", ".slang") else name
    inner = Path(stem).suffix.lstrip(".").lower()
    if inner in STAGES:
        return inner
    if inner in STAGE_SUFFIXES:
        return STAGE_SUFFIXES[inner]
    if path.suffix.lower() in (".hlsl", ".slang"):
        last = re.split(r"[._-]", stem)[-1].lower()
        for stage, words in STAGE_WORDS.items():
            if last in words:
                return stage
    return None


def entry_points(path: Path, text: str, stage: str | None = None) -> list[tuple[str, str]]:
    """(stage, entry point) of a file: its ``[shader("...")]`` functions, or ``main`` at the stage
    its name (or ``stage``) gives; [] where neither says."""
    found = []
    for kind, name in _ENTRY.findall(_COMMENTS.sub(" ", text)):
        st = ATTRIBUTE_STAGES.get(kind.lower())
        if st and (st, name) not in found:
            found.append((st, name))
    if found:
        return found
    st = stage or suffix_stage(path)
    return [(st, "main")] if st else []


def _library_path() -> Path | None:
    spec = importlib.util.find_spec("slangpy")
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        libs = sorted(Path(folder).glob("libslang-compiler.so*")) or sorted(Path(folder).glob("libslang.so*"))
        if libs:
            return libs[0]
    return None


def available() -> bool:
    return _library_path() is not None


class Slang:
    """The compiler library, loaded once a process; one global session, made on first use and
    used under a lock (a compile request is not shared between threads)."""

    _one: Slang | None = None
    _made = threading.Lock()

    @classmethod
    def get(cls) -> Slang:
        with cls._made:
            if cls._one is None:
                lib = _library_path()
                if lib is None:
                    raise ExtraMissing(NEED)
                cls._one = cls(lib)
            return cls._one

    def __init__(self, path: Path):
        lib = C.CDLL(str(path))
        vp = C.c_void_p
        lib.spCreateSession.restype, lib.spCreateSession.argtypes = vp, [C.c_char_p]
        lib.spCreateCompileRequest.restype, lib.spCreateCompileRequest.argtypes = vp, [vp]
        lib.spDestroyCompileRequest.restype, lib.spDestroyCompileRequest.argtypes = None, [vp]
        lib.spProcessCommandLineArguments.restype = C.c_int32
        lib.spProcessCommandLineArguments.argtypes = [vp, C.POINTER(C.c_char_p), C.c_int]
        lib.spCompile.restype, lib.spCompile.argtypes = C.c_int32, [vp]
        lib.spGetDiagnosticOutput.restype, lib.spGetDiagnosticOutput.argtypes = C.c_char_p, [vp]
        lib.spGetEntryPointCode.restype, lib.spGetEntryPointCode.argtypes = vp, [vp, C.c_int, C.POINTER(C.c_size_t)]
        lib.spGetDependencyFileCount.restype, lib.spGetDependencyFileCount.argtypes = C.c_int, [vp]
        lib.spGetDependencyFilePath.restype, lib.spGetDependencyFilePath.argtypes = C.c_char_p, [vp, C.c_int]
        lib.spGetBuildTagString.restype, lib.spGetBuildTagString.argtypes = C.c_char_p, []
        self.lib = lib
        self.session = lib.spCreateSession(None)
        self.lock = threading.Lock()
        self.version = f"slang {lib.spGetBuildTagString().decode(errors='replace')} ({path.name})"

    def compile(self, args: list[str]) -> tuple[bool, str, bytes | None, list[str]]:
        """(compiled, diagnostics text, SPIR-V, the files it read) for slangc-style ``args``."""
        lib = self.lib
        with self.lock:
            req = lib.spCreateCompileRequest(self.session)
            try:
                argv = [a.encode() for a in args]
                ok = lib.spProcessCommandLineArguments(req, (C.c_char_p * len(argv))(*argv), len(argv)) >= 0
                ok = ok and lib.spCompile(req) >= 0
                text = (lib.spGetDiagnosticOutput(req) or b"").decode("utf-8", "replace")
                if not ok:  # (the request's code and dependencies are not to be read after a failure: it crashes)
                    return False, text, None, []
                size = C.c_size_t(0)
                ptr = lib.spGetEntryPointCode(req, 0, C.byref(size))
                code = C.string_at(ptr, size.value) if ptr and size.value else None
                deps = [lib.spGetDependencyFilePath(req, i).decode("utf-8", "replace") for i in range(lib.spGetDependencyFileCount(req))]
                return code is not None, text, code, deps
            finally:
                lib.spDestroyCompileRequest(req)


SLANG_TIMEOUT_S = 120.0
CRASHED = "the Slang compiler crashed"


class SlangProcess:
    """The compiler in a child process (``serve``): one request at a time; a crash or a hang
    is an answer naming it, and the next request starts a fresh child."""

    def __init__(self):
        self.proc: subprocess.Popen | None = None
        self.version = ""

    def _start(self) -> None:
        code = "from vkclouds.shadercheck.slang import serve; serve()"
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        hello = receive(self.proc.stdout.fileno(), SLANG_TIMEOUT_S)
        if not isinstance(hello, dict) or "version" not in hello:
            self.close()
            raise ExtraMissing(hello.get("error", NEED) if isinstance(hello, dict) else NEED)
        self.version = hello["version"]

    def compile(self, args: list[str]) -> tuple[bool, str, bytes | None, list[str]]:
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        proc = self.proc  # (close() from another thread may end it meanwhile: that reads as a crash)
        try:
            send(proc.stdin, args)
            answer = receive(proc.stdout.fileno(), SLANG_TIMEOUT_S)
        except TimeoutError:
            self.close()
            return False, f"error: the Slang compiler did not finish within {SLANG_TIMEOUT_S:.0f} s", None, []
        except (OSError, ValueError):  # a pipe closed under it
            answer = None
        if answer is None:  # the child died on this request
            status = proc.wait()
            if self.proc is proc:
                self.close()
            why = signal.Signals(-status).name if status < 0 and -status in signal.valid_signals() else f"exit {status}"
            return False, f"error: {CRASHED} ({why}) on this entry point: a fault of the compiler, not a verdict on the shader", None, []
        return answer

    def close(self) -> None:
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait()
            for stream in (self.proc.stdin, self.proc.stdout):
                try:
                    stream.close()
                except OSError:
                    pass
            self.proc = None


def serve() -> None:
    """The child: the library's version, then one answer a request, until stdin ends."""
    fd, out = sys.stdin.fileno(), sys.stdout.buffer
    try:
        slang = Slang.get()
    except ExtraMissing as exc:
        send(out, {"error": str(exc)})
        return
    send(out, {"version": slang.version})
    crash_on = os.environ.get("VKCLOUDS_SLANG_CRASH_ON")  # for tests: a compiler crash on demand
    while (args := receive(fd)) is not None:
        if crash_on and any(crash_on in a for a in args):
            os.kill(os.getpid(), signal.SIGSEGV)
        send(out, slang.compile(args))


MAX_CHILDREN = 4  # compiler processes at most (each holds some 200 MB), whatever -j says
_idle: list[SlangProcess] = []
_all: set[SlangProcess] = set()
_pool_lock = threading.Condition()


def _take() -> SlangProcess:
    """An idle compiler process, a new one while fewer than MAX_CHILDREN exist, else the next
    to be given back."""
    with _pool_lock:
        while not _idle and len(_all) >= MAX_CHILDREN:
            _pool_lock.wait()
        if _idle:
            return _idle.pop()
        child = SlangProcess()
        _all.add(child)
        return child


def _give(child: SlangProcess) -> None:
    with _pool_lock:
        if child in _all:
            _idle.append(child)
        _pool_lock.notify()


def _compile(args: list[str]) -> tuple[bool, str, bytes | None, list[str]]:
    child = _take()
    try:
        return child.compile(args)
    finally:
        _give(child)


def close_children() -> None:
    """End every compiler process (at the end of a run, or to stop the compiles in flight: each
    answers as a crash); a later request starts them again."""
    with _pool_lock:
        children = list(_all)
    for child in children:
        child.close()


def unsettled(diagnostics) -> bool:
    """Whether a compile ended in the compiler's crash or hang: never cached."""
    return any(CRASHED in d.message or "Slang compiler did not finish" in d.message for d in diagnostics)


def version() -> str:
    """The compiler's version (part of every cache key)."""
    child = _take()
    try:
        if not child.version:
            child._start()
        return child.version
    finally:
        _give(child)


# error[E30015]: undefined identifier
#  --> shaders/sky.slang:5:54
#   |
# 5 | ... the source line
#   |         ^^^^^ undefined identifier 'x'.
_HEAD = re.compile(r"^(error|warning|note|fatal error)(?:\[E?(\w+)\])?: (.*)$")
_AT = re.compile(r"^\s*-->\s*(.+?):(\d+):(\d+)\s*$")
_CARET = re.compile(r"^\s*\|\s*\^+\s?(.*)$")


def _named(name: str, src: Path) -> str:
    """The file a message names, spelled as the checked file is where it is that file."""
    p = Path(name)
    try:
        if p.resolve() == src.resolve() or (not p.is_absolute() and (src.parent / p).resolve() == src.resolve()):
            return str(src)
    except OSError:
        pass
    if p.is_absolute():  # beside the checked file or under its folder: spelled from it, as includes are
        try:
            return str(src.parent / p.resolve().relative_to(src.parent.resolve()))
        except (OSError, ValueError):
            return str(p)
    return str(p)  # (relative: to the working folder, as the checked file is spelled)


def parse_diagnostics(text: str, src: Path, tag: str = "") -> list[Diagnostic]:
    """Slang's messages as diagnostics at the file and line each names (the checked file, line 1,
    where one names none)."""
    out: list[Diagnostic] = []
    lines = text.splitlines()
    for i, line in enumerate(lines):
        m = _HEAD.match(line)
        if not m:
            continue
        severity = "error" if m.group(1) in ("error", "fatal error") else "warning" if m.group(1) == "warning" else None
        if severity is None:
            continue  # a note belongs to the message above it
        path, row, col, msg = str(src), 1, 0, m.group(3).strip()
        for follow in lines[i + 1 : i + 8]:
            if _HEAD.match(follow):
                break
            at = _AT.match(follow)
            if at and at.group(1) != "command line":
                path, row, col = _named(at.group(1), src), int(at.group(2)), int(at.group(3))
            caret = _CARET.match(follow)
            if caret and caret.group(1).strip():
                msg = caret.group(1).strip().rstrip(".")
        out.append(Diagnostic(path, row, severity, f"{tag}{msg}", "compile", col))
    return out


def compile_slang(
    src: Path, stage: str, entry: str, language: str, *, include_dirs=(), defines=(), target_env: str = "vulkan1.2", tag: str = ""
) -> tuple[list[Diagnostic], bytes | None, list[str]]:
    """One entry point of an HLSL or Slang file to SPIR-V: (diagnostics, module or None, the files
    it read)."""
    # (-lang applies to the input files after it)
    # (the SPIR-V version of the target environment; a stage that needs more capabilities than
    # that profile names gets them, which Slang would warn of on every ray-tracing shader: E41012)
    args = ["-lang", language, str(src), "-target", "spirv", "-profile", PROFILES.get(target_env, "spirv_1_5"), "-warnings-disable", "41012"]
    # -g1: OpLine debug info, which maps spirv-val's findings back to the source lines (-g2 and
    # more are NonSemantic instructions, which need a device extension lavapipe lacks); -o asks
    # for the code, nothing is written
    args += ["-entry", entry, "-stage", SLANG_STAGES[stage], "-g1", "-o", str(src.with_suffix(".spv"))]
    for d in include_dirs:
        args += ["-I", str(d)]
    for d in defines:
        args.append(f"-D{d}")
    ok, text, code, deps = _compile(args)
    diags = []
    for d in parse_diagnostics(text, src, tag):  # (Slang says some twice)
        if d not in diags:
            diags.append(d)
    if sum(d.severity == "error" for d in diags) > 1:  # its closing "compilation ceased" adds nothing
        diags = [d for d in diags if not d.message.endswith("compilation ceased")]
    if not ok and not any(d.severity == "error" for d in diags):
        diags.append(Diagnostic(str(src), 1, "error", f"{tag}the Slang compiler failed with no message (entry point {entry!r}, {stage})", "compile"))
    return diags, code if ok else None, deps


def known_source_language(spirv: bytes) -> bytes:
    """The module with OpSource's language Slang (11) written as Unknown (0), for the validators
    that predate it; every other word as it was."""
    words = list(struct.unpack(f"<{len(spirv) // 4}I", spirv[: len(spirv) // 4 * 4]))
    i = 5
    while i < len(words):
        count, op = words[i] >> 16, words[i] & 0xFFFF
        if count == 0:
            break
        if op == 3 and count >= 2 and words[i + 1] == 11:  # OpSource Slang
            words[i + 1] = 0
        i += count
    return struct.pack(f"<{len(words)}I", *words)
