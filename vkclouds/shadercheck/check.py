"""`vkclouds check-shaders`: the shader-validation step users run in their CI and pre-commit
hooks.

- Every stage glslang knows (``NAME.STAGE`` or ``NAME.STAGE.glsl``, ``--stage`` for other
  names) is compiled with glslangValidator and its SPIR-V run through spirv-val, both for the
  chosen ``--target-env``. Include files (.glsl, .h, .inc) are checked where they are included.
- Files of one folder with the same stem form a program (cube.vert + cube.frag): the outputs of
  each stage are matched against the inputs of the next (location, type, a missing output).
- Where a Vulkan device is present, each module is made into a shader module (and a compute
  pipeline) with validation layers on, because a driver can reject SPIR-V that compiles.
- Variants: a config file (check-shaders.toml, or [tool.vkclouds.check-shaders] in
  pyproject.toml) holds include dirs, defines and per-glob matrices of defines; every
  combination is checked and each diagnostic names its variant.
- Files are checked in parallel (``-j``), results come out in a stable order, and each result is
  kept in a content-addressed cache (source, every file it includes, defines, target env, tool
  versions, device), so a re-run with nothing changed takes well under a second.

Output formats (vkclouds/shadercheck/report.py): text, json, github, sarif, junit."""

from __future__ import annotations

import base64
import binascii
import contextlib
import functools
import hashlib
import itertools
import json
import math
import os
import re
import tempfile
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from fnmatch import fnmatch
from pathlib import Path

from vkclouds.errors import ConfigError, VkcloudsError
from vkclouds.progress import progress as bar
from vkclouds.shadercheck import toolchain as toolchain_module
from vkclouds.shadercheck.driver import CRASHED, HUNG, RETRIED, DriverProcess, never_ran, unsettled
from vkclouds.shadercheck.needs import unmet
from vkclouds.shadercheck.slang import LANGUAGES, compile_slang, entry_points, known_source_language, language_of
from vkclouds.shadercheck.slang import NEED as SLANG_NEED
from vkclouds.shadercheck.slang import available as slang_available
from vkclouds.shadercheck.slang import close_children as close_slang
from vkclouds.shadercheck.slang import unsettled as slang_unsettled
from vkclouds.shadercheck.slang import version as slang_version
from vkclouds.shadercheck.toolchain import version as toolchain_version
from vkclouds.shadercheck.tools import (
    GRAPHICS_STAGES,
    MESH_STAGES,
    RAY_STAGES,
    STAGES,
    TARGET_ENV,
    TARGET_ENVS,
    VAL_FLAGS,
    Diagnostic,
    check_input_file,
    compile_glsl,
    is_include,
    layout_flags,
    printable,
    program_stem,
    run_tool,
    scan_includes,
    spirv_line,
    spirv_val,
    stage_of,
    stage_word_stem,
    stop_tools,
    tool,
    tools_may_run,
)
from vkclouds.spirv_reflect import interface
from vkclouds.worley.cache import cache_dir

MAX_VARIANTS = 4096  # combinations of one file's variants matrix (each is a glslangValidator run)
CHECKER_VERSION = "5"  # part of every cache key: a change to what a check does invalidates them
EXIT_OK, EXIT_ERRORS = 0, 1  # (2, bad usage, is every VkcloudsError's exit status in vkclouds/cli.py)
CONFIG_KEYS = {
    "include",
    "defines",
    "target-env",
    "variants",
    "spirv-val",
    "programs",
    "include-directive",
    "preamble",
    "toolchain",
    "language",
    "languages",
}
TOOLCHAINS = ("auto", "system", "cmeel")
TOOLCHAIN_NAMES = {"system": "glslangValidator and spirv-val on PATH", "cmeel": "glslang and SPIRV-Tools in process"}


def resolve_toolchain(chain: str) -> str:
    """``auto`` (the default): the library toolchain where its extra is installed (many times
    faster: no process a file), else the system's glslangValidator and spirv-val."""
    if chain != "auto":
        return chain
    return "cmeel" if toolchain_module.prefix() is not None else "system"


# graphics programs run their stages in this order; a mesh program is task -> mesh -> frag
PIPELINE_ORDER = ("task", "mesh", *GRAPHICS_STAGES)


@dataclass
class CheckConfig:
    """Settings from check-shaders.toml or pyproject.toml; paths and globs relative to ``root``."""

    root: Path | None = None
    source: str | None = None  # the file it came from
    include_dirs: list = field(default_factory=list)
    defines: list = field(default_factory=list)
    target_env: str | None = None
    variants: list = field(default_factory=list)  # (glob, {NAME: [values]}); a value None: NAME undefined
    spirv_val: list | None = None  # spirv-val's layout flags (None: inferred per file from its source)
    programs: list = field(default_factory=list)  # (name, [file globs]): programs named in the config
    include_directive: bool = True  # GL_GOOGLE_include_directive on for files that #include (as glslc)
    preamble: str = ""  # lines every file gets after its #version (a build system's prepended defines)
    toolchain: str | None = None  # auto (the default), system (glslangValidator, spirv-val on PATH) or cmeel (the toolchain extra)
    language: str | None = None  # the language of the files with GLSL stage suffixes (glsl; hlsl for SaschaWillems' shaders/hlsl)
    languages: list = field(default_factory=list)  # (glob, language): the same, per folder or file


_MACRO_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


def check_define(text: str, where: str = "-D") -> str:
    """``NAME`` or ``NAME=VALUE`` with NAME a C identifier (what glslangValidator's -D takes
    without a confusing error about the first line of every file)."""
    name = text.split("=", 1)[0]
    if not _MACRO_NAME.match(name):
        raise ConfigError(f"check-shaders: {where} {text!r}: a macro's name is a letter or _ then letters, digits or _ (NAME or NAME=VALUE)")
    return text


def _define_list(value, where: str) -> list[str]:
    if isinstance(value, dict):
        return [check_define(f"{k}={_text(v)}", where) for k, v in value.items()]
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return [check_define(v, where) for v in value]
    raise ConfigError(f"{where}: defines must be a list of NAME[=VALUE] strings or a table NAME = value")


def _text(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int | float | str):
        return str(v)
    raise ConfigError(f"a define's value must be a string, number or boolean, got {v!r}")


def load_config(path: str | Path | None = None, cwd: Path | None = None) -> CheckConfig:
    """The config at ``path``, else check-shaders.toml or pyproject.toml's
    [tool.vkclouds.check-shaders] in ``cwd``; an empty one if there is none."""
    cwd = Path(cwd or Path.cwd())
    candidates = [Path(path)] if path else [cwd / "check-shaders.toml", cwd / "pyproject.toml"]
    for cand in candidates:
        if not cand.is_file():
            if path:
                raise ConfigError(f"check-shaders: config file {cand} does not exist")
            continue
        try:
            data = tomllib.loads(cand.read_bytes().decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"check-shaders: {cand} is not valid TOML: {exc}") from None
        if cand.name == "pyproject.toml" or "tool" in data:  # a pyproject.toml-style file: its table
            data = data.get("tool", {}).get("vkclouds", {}).get("check-shaders")
            if data is None:
                if path:
                    raise ConfigError(f"check-shaders: {cand} has no [tool.vkclouds.check-shaders] table")
                continue
        return _parse_config(data, cand)
    return CheckConfig()


def _parse_config(data: dict, source: Path) -> CheckConfig:
    where = str(source)
    unknown = set(data) - CONFIG_KEYS
    if unknown:
        raise ConfigError(f"{where}: unknown check-shaders setting {sorted(unknown)[0]!r} (known: {', '.join(sorted(CONFIG_KEYS))})")
    cfg = CheckConfig(root=source.parent.resolve(), source=where)
    inc = data.get("include", [])
    if not (isinstance(inc, list) and all(isinstance(x, str) for x in inc)):
        raise ConfigError(f"{where}: include must be a list of folders")
    cfg.include_dirs = [str(cfg.root / x) for x in inc]
    cfg.defines = _define_list(data.get("defines", []), where)
    env = data.get("target-env")
    if env is not None and env not in TARGET_ENVS:
        raise ConfigError(f"{where}: target-env must be one of {', '.join(TARGET_ENVS)}, got {env!r}")
    cfg.target_env = env
    variants = data.get("variants", {})
    if not isinstance(variants, dict):
        raise ConfigError(f"{where}: variants must be a table of glob = {{NAME = [values]}}")
    for glob, matrix in variants.items():
        if not isinstance(matrix, dict) or not all(isinstance(v, list) and v for v in matrix.values()):
            raise ConfigError(f"{where}: variants.{glob!r} must be a table of NAME = [value, ...] (non-empty lists)")
        for name in matrix:  # as -D is: a name glslang would read as something else is refused here
            if not _MACRO_NAME.match(name):
                raise ConfigError(f"{where}: variants.{glob!r}: {name!r} is no macro name (a letter or _ then letters, digits or _)")
        # false: the variant leaves NAME undefined (#ifdef switches, like Unity's "_" keyword)
        cfg.variants.append((glob, {k: [None if x is False else _text(x) for x in v] for k, v in matrix.items()}))
    flags = data.get("spirv-val")
    if flags is not None:
        if not (isinstance(flags, list) and all(isinstance(f, str) and f in VAL_FLAGS for f in flags)):
            raise ConfigError(f"{where}: spirv-val must be a list of spirv-val layout flags from {', '.join(VAL_FLAGS)}, got {flags!r}")
        cfg.spirv_val = list(flags)
    programs = data.get("programs", {})
    if not isinstance(programs, dict) or not all(isinstance(v, list) and v and all(isinstance(x, str) for x in v) for v in programs.values()):
        raise ConfigError(f'{where}: programs must be a table of name = ["a.vert", "b.tesc", ..., "a.frag"] (file globs)')
    cfg.programs = [(name, list(files)) for name, files in programs.items()]
    _parse_languages(data, where, cfg)
    inc_dir = data.get("include-directive", True)
    if not isinstance(inc_dir, bool):
        raise ConfigError(f"{where}: include-directive must be true or false, got {inc_dir!r}")
    cfg.include_directive = inc_dir
    pre = data.get("preamble", "")
    if not isinstance(pre, str):
        raise ConfigError(f"{where}: preamble must be a string of GLSL lines, got {pre!r}")
    cfg.preamble = pre
    chain = data.get("toolchain")
    if chain is not None and chain not in TOOLCHAINS:
        raise ConfigError(f"{where}: toolchain must be one of {', '.join(TOOLCHAINS)}, got {chain!r}")
    cfg.toolchain = chain
    return cfg


def configured_language(cfg: CheckConfig, path: Path) -> str | None:
    """The language the config gives a file with a GLSL stage suffix: the last [languages] glob
    that matches it, else ``language``."""
    rel = _relative(cfg, path)
    hits = [lang for glob, lang in cfg.languages if _matches(rel, glob) or fnmatch(path.name, glob)]
    return hits[-1] if hits else cfg.language


def _parse_languages(data: dict, where: str, cfg: CheckConfig) -> None:
    language = data.get("language")
    if language is not None and language not in LANGUAGES:
        raise ConfigError(f"{where}: language must be one of {', '.join(LANGUAGES)}, got {language!r}")
    cfg.language = language
    languages = data.get("languages", {})
    if not isinstance(languages, dict) or not all(v in LANGUAGES for v in languages.values()):
        choices = " or ".join(f'"{x}"' for x in LANGUAGES)
        raise ConfigError(f"{where}: languages must be a table of glob = {choices} (the files with GLSL stage suffixes it matches)")
    cfg.languages = list(languages.items())


def _matches(rel: str, glob: str) -> bool:
    return fnmatch(rel, glob) or (glob.startswith("**/") and fnmatch(rel, glob[3:]))


def _relative(cfg: CheckConfig, path: Path) -> str:
    """``path`` as the config's globs see it: relative to the config's folder where inside it."""
    try:
        return path.resolve().relative_to(cfg.root).as_posix() if cfg.root else path.as_posix()
    except ValueError:
        return path.as_posix()


def variants_for(cfg: CheckConfig, path: Path) -> list[tuple]:
    """Every combination of the matrices whose glob matches ``path``: tuples of (NAME, value)."""
    rel = _relative(cfg, path)
    matrix: dict[str, list] = {}
    for glob, m in cfg.variants:
        if _matches(rel, glob):
            matrix.update(m)
    if not matrix:
        return [()]
    names = list(matrix)
    count = math.prod(len(matrix[n]) for n in names)
    if count > MAX_VARIANTS:
        sizes = " x ".join(f"{len(matrix[n])} ({n})" for n in names)
        raise ConfigError(
            f"check-shaders: the variants matrix for {rel} has {count:,} combinations ({sizes}); "
            f"at most {MAX_VARIANTS:,} are checked: split it, or name fewer values"
        )
    return [tuple(zip(names, combo, strict=True)) for combo in itertools.product(*(matrix[n] for n in names))]


def variant_label(variant: tuple) -> str:
    return " ".join(f"{n} undefined" if v is None else f"{n}={v}" for n, v in variant)


def variant_defines(variant: tuple) -> list[str]:
    """The -D (NAME=VALUE) and -U ("!NAME") items of a variant."""
    return [f"!{n}" if v is None else f"{n}={v}" for n, v in variant]


@dataclass
class Discovery:
    shaders: list  # (path, stage)
    includes: list  # include files, checked where included
    other: list  # files that are neither
    broken: list = field(default_factory=list)  # symbolic links that lead nowhere (or in a loop)
    entries: list = field(default_factory=list)  # each shader's entry point: None (GLSL's main), or an HLSL/Slang function

    def add(self, path: Path, stage: str | None = None) -> None:
        """A file found: its stages (an HLSL or Slang file, one an entry point: slang.py), or an
        include (.hlsli, or an HLSL or Slang module without entry points), or other."""
        if path.suffix.lower() in (".hlsl", ".slang"):
            try:
                text = path.read_bytes().decode("utf-8", "replace")
            except OSError:
                text = ""
            found = entry_points(path, text, stage)
            if not found:
                self.includes.append(path)  # a module others import or include
            for st, entry in found:
                self.shaders.append((path, st))
                self.entries.append(entry)
            return
        s = stage or stage_of(path)
        if s:
            self.shaders.append((path, s))
            self.entries.append(None)
        elif is_include(path):
            self.includes.append(path)
        else:
            self.other.append(path)


def discover(paths, stage: str | None = None) -> Discovery:
    """The stage files to check under ``paths``; ConfigError for a path that is missing or
    unreadable, or a file named on the command line whose stage is unknown."""
    found = Discovery([], [], [])
    for p in map(Path, paths):
        if not p.exists():
            raise ConfigError(f"check-shaders: {p} does not exist")
        if p.is_dir():
            entries = sorted(x for x in p.rglob("*") if not any(part.startswith(".") for part in x.relative_to(p).parts))
            found.broken += [x for x in entries if x.is_symlink() and not x.exists()]
            for f in (x for x in entries if x.is_file()):
                found.add(f)
            continue
        why = check_input_file(p)
        if why:
            raise ConfigError(f"check-shaders: cannot read {p}: {why}")
        before = len(found.shaders)
        found.add(p, stage)
        if len(found.shaders) == before:
            hint = " (an include file is checked where it is included)" if is_include(p) else ""
            if p.suffix.lower() in (".hlsl", ".slang"):
                hint = ' (no [shader("...")] entry point, and no stage in its name: NAME.STAGE.hlsl, NAME_vs.hlsl ...)'
            raise ConfigError(
                f"check-shaders: cannot tell the stage of {p}{hint}; name it NAME.STAGE or NAME.STAGE.glsl, or give --stage ({' '.join(STAGES)})"
            )
    if not found.shaders:
        raise ConfigError(f"check-shaders: no shaders ({' '.join('.' + s for s in STAGES)} .hlsl .slang) under {' '.join(map(str, paths))}")
    return found


@dataclass
class Job:
    path: Path
    stage: str
    variant: tuple
    defines: list
    include_dirs: list
    key: str = ""
    diagnostics: list = field(default_factory=list)
    spirv: bytes | None = None
    cached: bool = False
    not_checked: str | None = None  # why the device did not check it
    includes: object = None  # scan_includes(), once the cache key is made
    compiled: bool = False  # glslangValidator and spirv-val have run
    finished: bool = False  # every check of this file and variant is done (an interrupted run reports these)
    val_flags: list | None = None  # spirv-val's layout flags from the config (None: inferred from the source)
    front_end: tuple = (True, "")  # (include-directive, preamble) from the config
    toolchain: str = "system"
    unsettled: bool = False  # the driver crashed or hung on it: not cached
    language: str = "glsl"  # or hlsl, slang: compiled by the Slang compiler (slang.py)
    entry: str | None = None  # the HLSL or Slang entry point (None: GLSL's main)

    @property
    def ok(self) -> bool:
        return not any(d.severity == "error" for d in self.diagnostics)

    @property
    def label(self) -> str:
        """What tells this job from the file's others: its entry point (where a file has several),
        its variant."""
        own = variant_label(self.variant)
        if self.entry not in (None, "main"):
            return f"{self.entry}, {own}" if own else self.entry
        return own


STOPPED = "not checked on the device: the run was stopped first"


@dataclass
class Report:
    jobs: list = field(default_factory=list)
    programs: int = 0  # programs of two or more stages linked
    pipelines: int = 0  # pipelines built on the device (or their results taken from the cache)
    includes: int = 0
    other: int = 0
    device: str | None = None
    note: str | None = None
    cached: int = 0
    source_root: str | None = None  # SARIF paths are relative to it (None: the working directory)
    target_env: str = TARGET_ENV
    unfinished: int = 0  # files (and variants) an interrupted run did not get to
    interrupted: bool = False  # stopped by a signal (unfinished may be 0: stopped in a driver check)
    link_note: str | None = None  # broken symbolic links skipped
    config_note: str | None = None  # a config's variants glob that matches no file checked
    alone: int = 0  # graphics-stage files in no program (checked alone: no linking, no pipeline)
    slang_missing: int = 0  # HLSL and Slang files not checked: the slang extra is not installed
    slang_files: int = 0  # HLSL and Slang files the Slang compiler compiled
    toolchain: str | None = None  # the one that ran (system or cmeel), named in the summary

    @property
    def failed(self) -> list:
        return [j for j in self.jobs if not j.ok]

    @property
    def diagnostics(self) -> list:
        return [d for j in self.jobs for d in j.diagnostics]

    def summary(self) -> str:
        files = len({j.path for j in self.jobs})
        unit = "shader(s)" if len(self.jobs) == files else f"shader variant(s) of {files} file(s)"
        parts = []
        if self.programs:
            parts.append(f"{self.programs} program(s) linked")
        if self.toolchain:
            parts.append(f"{self.toolchain} toolchain ({TOOLCHAIN_NAMES[self.toolchain]})")
        if self.slang_files:
            parts.append(f"the Slang compiler for {self.slang_files} HLSL/Slang file(s)")
        parts.append(f"driver checks on {self.device}" if self.device else "no driver checks")
        if self.pipelines:
            parts.append(f"{self.pipelines} pipeline(s) built")
        if self.alone:
            parts.append(f"{self.alone} stage file(s) in no program")
        not_checked = sum(1 for j in self.jobs if j.not_checked and j.not_checked != STOPPED)
        if not_checked:
            parts.append(f"{not_checked} not checked on this device")
        stopped = sum(1 for j in self.jobs if j.not_checked == STOPPED)
        if stopped:
            parts.append(f"{stopped} compiled but stopped before the driver checks")
        skipped = []
        if self.includes:
            skipped.append(f"{self.includes} include file(s) (.glsl .h .inc: checked where included)")
        if self.other:
            skipped.append(f"{self.other} other file(s) (not shaders)")
        if skipped:
            parts.append("skipped " + " and ".join(skipped))
        if self.cached:
            parts.append(f"{self.cached} from the cache")
        if self.slang_missing:
            parts.append(f"{self.slang_missing} HLSL/Slang file(s) not checked: {SLANG_NEED}")
        tail = "; ".join(parts)
        if self.unfinished or self.interrupted:
            return (
                f"check-shaders: INTERRUPTED after {len(self.jobs)} {unit}, {len(self.failed)} with errors; "
                f"{self.unfinished} not checked ({self.target_env}; {tail})"
            )
        if self.failed:
            return f"check-shaders: FAIL, {len(self.failed)} of {len(self.jobs)} {unit} have errors ({self.target_env}; {tail})"
        return f"check-shaders: OK, all {len(self.jobs)} {unit} compile, validate and link ({self.target_env}; {tail})"


# ------------------------------------------------------------------------------------ cache
def cache_root() -> Path:
    return cache_dir() / "check-shaders"


def tool_versions(toolchain: str = "system") -> str:
    """glslangValidator's and spirv-val's versions (part of every cache key)."""
    if toolchain == "cmeel":
        return toolchain_version()
    out = []
    for name in ("glslangValidator", "spirv-val"):
        run = run_tool([tool(name), "--version"], timeout_s=20)
        out.append(f"{name}: {run.output.strip()}")
    return "\n".join(out)


def job_key(job: Job, env: str, tools: str, device: str) -> str:
    h = hashlib.sha256()
    # not the file's own path: entries store its diagnostics without it (_portable) and are
    # labelled with the file that asks (_relabelled), so identical files share one, each under its name
    for part in (
        CHECKER_VERSION,
        tools,
        env,
        device,
        job.stage,
        f"{job.language} {job.entry}",
        "\0".join(job.defines),
        "\0".join(map(str, job.include_dirs)),
        "\0".join(job.val_flags) if job.val_flags is not None else "inferred",
        f"include-directive={job.front_end[0]}\0{job.front_end[1]}",
        str(job.path.resolve().parent),  # includes resolve from the file's folder
    ):
        h.update(part.encode() + b"\1")
    try:
        h.update(job.path.read_bytes())
    except OSError:
        return ""  # unreadable now: _compile_job reports it, and nothing is cached for it
    job.includes = scan_includes(job.path, job.include_dirs)
    if job.language == "slang":  # what `import` may read: the modules beside it and under its include folders
        h.update(_slang_modules(job.path.resolve().parent, tuple(map(str, job.include_dirs))).encode())
    for f in job.includes.files:
        h.update(str(f).encode() + b"\1")
        try:
            h.update(f.read_bytes())
        except OSError:
            h.update(b"<unreadable>")
    return h.hexdigest()


@functools.lru_cache(maxsize=256)
def _slang_modules_cached(folders: tuple, stamp: tuple) -> str:
    h = hashlib.sha256()
    for folder in folders:
        for f in sorted(Path(folder).rglob("*.slang")) if Path(folder).is_dir() else ():
            h.update(str(f).encode() + b"\1")
            with contextlib.suppress(OSError):
                h.update(f.read_bytes())
    return h.hexdigest()


def _slang_modules(folder: Path, include_dirs: tuple) -> str:
    """A digest of every Slang module a file in ``folder`` could import (its folder's and its
    include folders' .slang files, with their contents): an imported module's change is a new
    cache key. (Memoised on the files' names, sizes and times: once a folder and run.)"""
    folders = (str(folder), *include_dirs)
    stamp = []
    for d in folders:
        for f in sorted(Path(d).rglob("*.slang")) if Path(d).is_dir() else ():
            with contextlib.suppress(OSError):
                st = f.stat()
                stamp.append((str(f), st.st_size, st.st_mtime_ns))
    return _slang_modules_cached(folders, tuple(stamp))


def _cache_get(root: Path, key: str, kind: str = "job") -> dict | None:
    """A cache entry, verified: a file's (diagnostics, SPIR-V, not_checked) or a program's
    (problems); None for a miss or an entry that is damaged (it is then written anew)."""
    if not key:
        return None
    try:
        entry = json.loads((root / key[:2] / f"{key}.json").read_text())
        if kind == "program":
            if not (isinstance(entry["problems"], list) and all(isinstance(p, str) for p in entry["problems"])):
                return None
            return entry
        entry["diagnostics"] = [Diagnostic(**d) for d in entry["diagnostics"]]
        if not all(isinstance(d.path, str) and isinstance(d.line, int) and isinstance(d.message, str) for d in entry["diagnostics"]):
            return None
        spirv = entry.get("spirv")
        entry["spirv"] = base64.b64decode(spirv, validate=True) if spirv else None
        if entry["spirv"] is not None and entry["spirv"][:4] != b"\x03\x02\x23\x07":  # SPIR-V's magic number
            return None
        if not isinstance(entry.get("not_checked"), str | None):
            return None
        return entry
    except (OSError, ValueError, KeyError, TypeError, AttributeError, binascii.Error):
        return None


SELF = "\0SELF\0"  # a cached diagnostic's own file, whichever file it is read for


def _portable(d: Diagnostic, job: Job) -> dict:
    """A diagnostic as the cache stores it: the job's own path and name replaced by SELF."""
    out = d.as_dict()
    own = str(job.path)
    out["path"] = SELF if d.path == own else d.path
    out["message"] = d.message.replace(own, SELF).replace(f"included from {printable(job.path.name)}", f"included from {SELF}")
    return out


def _relabelled(d: Diagnostic, job: Job) -> Diagnostic:
    own = str(job.path)
    return replace(
        d,
        path=own if d.path == SELF else d.path,
        message=d.message.replace(f"included from {SELF}", f"included from {printable(job.path.name)}").replace(SELF, own),
    )


def _cache_put(root: Path, key: str, job: Job) -> None:
    _cache_put_raw(
        root,
        key,
        {
            "diagnostics": [_portable(x, job) for x in job.diagnostics],
            "not_checked": job.not_checked.replace(str(job.path), SELF) if job.not_checked else None,
            "spirv": base64.b64encode(job.spirv).decode() if job.spirv else None,
        },
    )


def _cache_put_raw(root: Path, key: str, entry: dict) -> None:
    d = root / key[:2]
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-")
    except OSError:  # a read-only cache only costs the next run its speed
        return
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(entry, f)
        os.replace(tmp, d / f"{key}.json")
    except OSError:  # a full disk: no half entry, no temp file left
        with contextlib.suppress(OSError):
            os.unlink(tmp)


# ------------------------------------------------------------------------------------ checks
def _utf8_problem(data: bytes) -> tuple[int, int, str] | None:
    try:
        data.decode("utf-8")
        return None
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        return line, col, f"not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column {col}"


def _include_problem(inc, src: Path, tag: str) -> Diagnostic | None:
    """An #include cycle, or an included file that is not UTF-8 text (held to the file's rule)."""
    if inc.cycle:
        chain, where, line = inc.cycle
        names = " -> ".join(p.name for p in chain)
        # named at the shader checked too, as other errors in included files are
        origin = f" (in a file included from {printable(src.name)})" if Path(where) != src else ""
        return Diagnostic(str(where), line, "error", f"{tag}#include cycle: {names}{origin}", "check")
    for f in inc.files:
        try:
            bad = _utf8_problem(f.read_bytes())
        except OSError:
            continue
        if bad:
            return Diagnostic(str(f), bad[0], "error", f"{tag}{bad[2]} (included from {printable(src.name)})", "check", bad[1])
    return None


def _compile_job(job: Job, env: str, tmp: Path, index: int) -> None:
    """glslangValidator and spirv-val for one file and variant (runs in a worker thread)."""
    src, label = job.path, job.label
    tag = f"[{label}] " if label else ""

    def diag(line, msg, step, col=0):
        return Diagnostic(str(src), line, "error", f"{tag}{msg}", step, col)

    try:
        data = src.read_bytes()
    except OSError as exc:
        job.diagnostics = [diag(1, f"cannot read it: {exc.strerror or exc}", "check")]
        return
    bad = _utf8_problem(data)
    if bad:
        job.diagnostics = [diag(bad[0], bad[2], "check", bad[1])]
        return
    inc = job.includes or scan_includes(src, job.include_dirs)
    problem = _include_problem(inc, src, tag)
    if problem:
        job.diagnostics = [problem]
        return
    spv = tmp / f"{index}.spv"
    if job.language != "glsl":
        _compile_slang_job(job, env, spv, tag)
        return
    diags = compile_glsl(
        src,
        spv,
        include_dirs=job.include_dirs,
        defines=job.defines,
        target_env=env,
        stage=job.stage,
        include_directive=job.front_end[0],
        preamble=job.front_end[1],
        toolchain=job.toolchain,
    )
    errors = [d for d in diags if d.severity == "error"]
    if len(errors) > 1:  # glslang's follow-on noise ("Missing entry point", "compilation terminated") adds nothing
        diags = [
            d
            for d in diags
            if "Missing entry point" not in d.message
            and d.message.strip() != "'' : compilation terminated"
            and "'#extension' : extra tokens -- expected newline" not in d.message  # after "extension not supported"
        ]
    if not errors:
        flags = job.val_flags
        if flags is None:
            texts = [data]
            for f in inc.files:
                with contextlib.suppress(OSError):
                    texts.append(f.read_bytes())
            flags = layout_flags(texts)
        diags += spirv_val(spv, str(src), env, flags, job.toolchain, data)
    if label:
        for d in diags:
            d.message = f"{tag}{d.message}"
    job.diagnostics = diags
    if not any(d.severity == "error" for d in diags) and spv.exists():
        job.spirv = spv.read_bytes()


def _compile_slang_job(job: Job, env: str, spv: Path, tag: str) -> None:
    """The Slang compiler and spirv-val for one HLSL or Slang entry point and variant."""
    diags, code, _ = compile_slang(
        job.path, job.stage, job.entry or "main", job.language, include_dirs=job.include_dirs, defines=job.defines, target_env=env, tag=tag
    )
    if code is not None:
        code = known_source_language(code)
        spv.write_bytes(code)
        checked = spirv_val(spv, str(job.path), env, job.val_flags or [], job.toolchain, None)
        for d in checked:
            d.message = f"{tag}{d.message}"
        diags += checked
    job.diagnostics = diags
    job.unsettled = job.unsettled or slang_unsettled(diags)
    if code is not None and not any(d.severity == "error" for d in diags):
        job.spirv = code


# stages whose modules and pipelines need a device extension (vkclouds/gpu/context.py enables it
# for check-shaders wherever the device has it)
_NEEDS = {**{s: "VK_KHR_ray_tracing_pipeline" for s in RAY_STAGES}, **{s: "VK_EXT_mesh_shader" for s in MESH_STAGES}}


def _device_job(job: Job, dev, werror: bool = False) -> None:
    ext = _NEEDS.get(job.stage)
    if ext and ext not in dev.shader_extensions:
        lacks = "the features of" if ext in dev.device_extensions else "no"
        job.not_checked = f"not checked on this device: {dev.device_name} has {lacks} {ext}"
        return
    missing = unmet(job.spirv, dev.features, dev.device_extensions | dev.shader_extensions, dev.api)
    if missing:  # the module's own verdict: the same alone or in its folder
        job.not_checked = f"not checked on this device: {dev.device_name} lacks " + "; ".join(missing)
        return
    tag = f"[{job.label}] " if job.label else ""
    problems = dev.check("module", job.spirv, str(job.path))
    job.unsettled = unsettled(problems)
    for msg in problems:
        if msg.startswith("not checked on this device"):  # a limit of the device the shader needs more than
            job.not_checked = msg
        else:
            path, line = driver_line(job, msg)
            job.diagnostics.append(Diagnostic(path, line, driver_severity(msg, werror), f"{tag}{msg}", "driver"))


def driver_line(job: Job, msg: str) -> tuple[str, int]:
    """Where in the GLSL a driver's or the layer's message about ``job``'s module points: the
    instruction it counts ("line N", from spirv-val inside the layer) or the name its
    disassembly shows (spirv_line()); else line 1 of the file."""
    m = re.search(r"\bline (\d+):", msg)
    if job.spirv and (m or "%" in msg):
        try:
            source = job.path.read_bytes()
        except OSError:
            source = None
        found = spirv_line(job.spirv, int(m.group(1)) if m else 0, msg, source, str(job.path))
        if found:
            return found
    return str(job.path), 1


def _input_line(path: Path, name: str) -> int:
    """The line declaring input ``name`` (1 if it cannot be found)."""
    try:
        text = path.read_text("utf-8", "replace")
    except OSError:
        return 1
    m = re.search(rf"\bin\b[^;{{}}]*?\b{re.escape(name)}\b\s*(\[[^\]]*\]\s*)?;", text)
    return text.count("\n", 0, m.start()) + 1 if m else 1


MESH_STAGES = ("task", "mesh")
VERTEX_STAGES = ("vert", "tesc", "tese", "geom")
MIDDLE_STAGES = ("tesc", "tese", "geom")  # between a vertex shader and the fragment shader


def named_programs(cfg: CheckConfig | None, jobs: list) -> list[dict[str, dict[tuple, Job]]]:
    """The config's [programs], each stage -> variant -> job: every file glob (relative to the
    config's folder, or a file name) must match stage files, and a program holds one file a
    stage; ConfigError naming the program otherwise."""
    out = []
    for name, globs in cfg.programs if cfg else ():
        stages: dict[str, dict[tuple, Job]] = {}
        paths: dict[str, Path] = {}
        for glob in globs:
            hits = [j for j in jobs if j.stage in PIPELINE_ORDER and _program_match(cfg, j.path, glob)]
            if not hits:
                raise ConfigError(f"{cfg.source}: programs.{name}: {glob!r} matches no stage file checked")
            for j in hits:
                if j.stage in paths and paths[j.stage] != j.path:
                    raise ConfigError(f"{cfg.source}: programs.{name} has two {j.stage} stages: {paths[j.stage].name} and {j.path.name}")
                paths[j.stage] = j.path
                stages.setdefault(j.stage, {})[j.variant] = j
        out.append(stages)
    return out


def _program_match(cfg: CheckConfig, path: Path, glob: str) -> bool:
    try:
        rel = path.resolve().relative_to(cfg.root).as_posix() if cfg.root else path.as_posix()
    except ValueError:
        rel = path.as_posix()
    return _matches(rel, glob) or fnmatch(path.name, glob)


def program_groups(jobs: list, cfg: CheckConfig | None = None) -> list[dict[str, dict[tuple, Job]]]:
    """The programs of the stage files, each stage -> variant -> job: those the config names
    ([programs]), then, for the files they leave out, the files of one folder and stem (less a
    word naming the stage: _stems); a mesh
    program (task, mesh) and a vertex one sharing a stem are two programs, each with the stem's
    fragment shader, never one chaining a mesh stage into a vertex stage; and, in a folder whose
    files no stem groups (vert_shader.vert, frag_shader.frag), its lone chain: at most one file
    of each stage, a vertex or mesh stage and a fragment shader among them. Stems of middle stages
    alone (tessellation, geometry) join the folder's one vertex program."""
    named = named_programs(cfg, jobs)
    claimed = {j.path for stages in named for per in stages.values() for j in per.values()}
    free = [j for j in jobs if j.stage in PIPELINE_ORDER and j.path not in claimed]
    stems = _stems(free)
    by_stem: dict[tuple, dict[str, dict[tuple, Job]]] = {}
    for j in free:
        by_stem.setdefault((j.path.parent.resolve(), stems[j.path]), {}).setdefault(j.stage, {})[j.variant] = j
    _join_middle_stems(by_stem)
    groups, leftovers = _stem_programs(by_stem)
    return [*named, *groups, *_lone_chains(leftovers)]


def _stems(jobs: list) -> dict[Path, str]:
    """Each stage file's program stem: its name's, less a word naming its stage (stage_word_stem:
    vert_shader.vert and frag_shader.frag are one program, as are foo_vs.vert and foo_ps.frag);
    where that would give two files of one folder and stage the same stem, their own stems."""
    plain = {j.path: program_stem(j.path) for j in jobs}
    worded = {j.path: stage_word_stem(plain[j.path], j.stage) for j in jobs}
    files: dict[tuple, set] = {}
    for j in jobs:
        files.setdefault((j.path.parent.resolve(), j.stage, worded[j.path]), set()).add(j.path)
    for paths in files.values():
        if len(paths) > 1:  # foo.vert and foo_vs.vert: both keep their own stems
            for path in paths:
                worded[path] = plain[path]
    return worded


def _join_middle_stems(by_stem: dict) -> None:
    """Stems of middle stages alone (displacement.tesc + .tese, multiview.geom) join their
    folder's one vertex program, where there is exactly one and it lacks those stages (base.vert
    ... base.frag)."""
    middle = set(MIDDLE_STAGES)
    for folder in {f for f, _ in by_stem}:
        stems = {k: v for k, v in by_stem.items() if k[0] == folder}
        mids = [k for k, v in stems.items() if set(v) <= middle]
        vertex = [k for k, v in stems.items() if "vert" in v]
        if not mids or len(vertex) != 1:
            continue
        joined: dict[str, list] = {}
        for k in mids:
            for st, per in stems[k].items():
                joined.setdefault(st, []).append(per)
        target = by_stem[vertex[0]]
        if all(len(p) == 1 for p in joined.values()) and ("tesc" in joined) == ("tese" in joined) and not set(joined) & set(target):
            target.update({st: p[0] for st, p in joined.items()})
            for k in mids:
                del by_stem[k]


def _stem_programs(by_stem: dict) -> tuple[list, dict]:
    """The programs of the stems of two stages or more (a mesh and a vertex program sharing a
    stem: two, each with the stem's fragment shader), and the folders' single-stage stems left."""
    groups: list = []
    leftovers: dict[Path, list[dict]] = {}
    for (folder, _), stages in by_stem.items():
        if len(stages) < 2:
            leftovers.setdefault(folder, []).append(stages)
            continue
        mesh = {s: v for s, v in stages.items() if s in MESH_STAGES}
        vertex = {s: v for s, v in stages.items() if s in VERTEX_STAGES}
        frag = {s: v for s, v in stages.items() if s == "frag"}
        if mesh and vertex:
            groups += [{**mesh, **frag}, {**vertex, **frag}]
        else:
            groups.append(stages)
    return groups, leftovers


def _lone_chains(leftovers: dict) -> list:
    """In a folder whose files no stem groups, its lone chain: at most one file of each stage, a
    vertex or mesh stage and a fragment shader among them (never both a vertex and a mesh stage)."""
    out = []
    for singles in leftovers.values():
        merged: dict[str, list] = {}
        for stages in singles:
            for st, per in stages.items():
                merged.setdefault(st, []).append(per)
        chain = {st: pers[0] for st, pers in merged.items() if st in PIPELINE_ORDER}
        one_each = all(len(pers) == 1 for pers in merged.values())
        starts = "vert" in chain or "mesh" in chain
        if one_each and starts and "frag" in chain and not ({"vert"} <= set(chain) and set(chain) & set(MESH_STAGES)):
            if ("tesc" in chain) == ("tese" in chain):
                out.append(chain)
    return out


def link_programs(jobs: list, cfg: CheckConfig | None = None) -> list[dict]:
    """Match each stage's outputs against the next stage's inputs, per program (same folder and
    stem) and variant; errors go to the consuming stage's job. Returns the programs linked (stage
    -> job)."""
    groups = []
    for stage_jobs in program_groups(jobs, cfg):
        # a variant of one stage links with the same variant of the others, or their only one
        for v in dict.fromkeys(v for per in stage_jobs.values() for v in per):
            pick = {s: per.get(v) or (next(iter(per.values())) if len(per) == 1 else None) for s, per in stage_jobs.items()}
            groups.append({s: j for s, j in pick.items() if j is not None})
    linked = []
    for stages in groups:
        order = [s for s in PIPELINE_ORDER if s in stages]
        if len(order) < 2:
            continue
        linked.append(stages)
        if not all(stages[s].spirv for s in order):
            continue  # a stage that does not compile has its own errors
        faces = {s: interface(stages[s].spirv) for s in order}
        for prev, nxt in itertools.pairwise(order):
            if prev == "task":
                continue  # task -> mesh passes a payload, not locations
            outs = {(v.location, v.component): v for v in faces[prev][2]}
            consumer = stages[nxt]
            tag = f"[{consumer.label}] " if consumer.label else ""
            for v in faces[nxt][1]:
                o = outs.get((v.location, v.component))
                where = stages[prev].path.name
                if o is None:
                    msg = f"{tag}input '{v.name}' (location {v.location}) has no matching output in {where}"
                elif o.type != v.type:
                    msg = f"{tag}input '{v.name}' (location {v.location}) is {v.type} but {where} writes {o.type} ('{o.name}')"
                else:
                    continue
                d = Diagnostic(str(consumer.path), _input_line(consumer.path, v.name), "error", msg, "link")
                if d not in consumer.diagnostics:  # a stage shared by several variants links once a variant
                    consumer.diagnostics.append(d)
    return linked


def list_programs(paths, *, stage: str | None = None, config: CheckConfig | None = None) -> list[list[str]]:
    """The programs check-shaders would link and build, as lists of their stage files (in
    pipeline order), without compiling anything: what `check-shaders --list-programs` prints."""
    # (the grouping does not depend on the config's defines or include dirs)
    found = discover(paths, stage)
    jobs = [Job(path, st, (), [], []) for path, st in found.shaders]  # (variants link alike: one is enough here)
    out = []
    for stages in program_groups(jobs, config):
        files = [str(next(iter(stages[s].values())).path) for s in PIPELINE_ORDER if s in stages]
        if len(files) > 1:
            out.append(files)
    return out


def depfile_inputs(report) -> list[str]:
    """Every shader checked and every file they include, once each, in order."""
    deps = dict.fromkeys(str(j.path) for j in report.jobs)
    for j in report.jobs:
        for f in j.includes.files if j.includes is not None else scan_includes(j.path, j.include_dirs).files:
            deps[str(f)] = None
    return list(deps)


def depfile_text(report, target: str, config: CheckConfig | None = None) -> str:
    """A Makefile-style depfile (what ninja's ``depfile =`` and make's ``-include`` read):
    ``target`` depends on every shader checked, every file they include and the config."""

    def esc(p) -> str:
        return str(p).replace("\\", "\\\\").replace(" ", "\\ ").replace("#", "\\#").replace("$", "$$")

    deps = dict.fromkeys(depfile_inputs(report))
    if config is not None and config.source:
        deps[config.source] = None
    return f"{esc(target)}: " + " \\\n  ".join(esc(d) for d in deps) + "\n"


def driver_severity(msg: str, werror: bool) -> str:
    """A driver check's problem is an error, but for the validation layer's warnings (``werror``: errors too)."""
    return "warning" if msg.startswith(("validation warning:", RETRIED)) and not werror else "error"


def check_shaders(
    paths,
    *,
    include_dirs=(),
    defines=(),
    use_device: bool = True,
    gpu: str | None = None,
    stage: str | None = None,
    target_env: str | None = None,
    jobs: int | None = None,
    use_cache: bool = True,
    config: CheckConfig | None = None,
    progress: bool = True,
    werror: bool = False,
    performance: bool = False,
    toolchain: str | None = None,
) -> Report:
    """``werror``: the validation layer's warnings fail a file too (by default they are warnings);
    ``performance``: the layer's performance warnings too (off by default: they say what could
    run faster, never that a shader is wrong)."""
    cfg = config or CheckConfig()
    env = target_env or cfg.target_env or TARGET_ENV
    _check_options(env, toolchain or cfg.toolchain or "auto", stage, defines)
    chain = resolve_toolchain(toolchain or cfg.toolchain or "auto")
    found = discover(paths, stage)
    report = Report(includes=len(found.includes), other=len(found.other), target_env=env, toolchain=chain)
    if found.broken:
        names = ", ".join(str(b) for b in found.broken[:3]) + (f" and {len(found.broken) - 3} more" if len(found.broken) > 3 else "")
        report.link_note = f"skipped {len(found.broken)} symbolic link(s) that lead nowhere or in a loop: {names}"
    work: list[Job] = []
    for (path, st), entry in zip(found.shaders, found.entries, strict=True):
        incs = [*map(str, include_dirs), *cfg.include_dirs, str(path.parent / "include")]
        language = language_of(path, configured_language(cfg, path))
        for v in variants_for(cfg, path):
            work.append(
                Job(
                    path,
                    st,
                    v,
                    [*cfg.defines, *defines, *variant_defines(v)],
                    incs,
                    val_flags=cfg.spirv_val,
                    front_end=(cfg.include_directive, cfg.preamble),
                    toolchain=chain,
                    language=language,
                    entry=entry if language != "glsl" else None,
                )
            )
    if any(j.language != "glsl" for j in work) and not slang_available():
        # the Slang compiler is an extra: its files are one note, never a crash or a silent skip
        report.slang_missing = len({j.path for j in work if j.language != "glsl"})
        work = [j for j in work if j.language == "glsl"]
    report.slang_files = len({j.path for j in work if j.language != "glsl"})
    named_programs(cfg, work)  # a [programs] entry that matches nothing: said before any work
    unused = [glob for glob, _ in cfg.variants if not any(_matches(_relative(cfg, p), glob) for p, _ in found.shaders)]
    if unused:  # a glob that matches no file checked (a typo, a moved file): the matrix does nothing
        report.config_note = "warning: " + "; ".join(f"variants.{g!r} in {cfg.source} matches no shader checked" for g in unused)
    ctx, device_id, unchecked = _open_device(report, env, gpu, performance, werror) if use_device else (None, "no device", None)
    try:
        _run_checks(report, work, env, ctx, device_id, jobs, use_cache, use_device, progress, werror, cfg)
    except BaseException as exc:
        if isinstance(exc, Exception):
            raise
        # Ctrl-C or SIGTERM: what was finished is reported (the CLI prints it, then exits 130/143)
        for j in work:
            if j.compiled and not j.finished and j.ok:
                j.not_checked = STOPPED
        done = [j for j in work if j.finished or j.compiled]
        report.jobs, report.unfinished, report.interrupted = done, len(work) - len(done), True
        exc.report = report
        raise
    finally:
        if ctx is not None:
            ctx.close()
    if unchecked:  # (a vulkan1.3 run on a driver without Vulkan 1.3, say): each file says so
        for j in work:
            if j.ok and j.spirv and not j.not_checked:
                j.not_checked = unchecked
    report.jobs = work
    return report


def _check_options(env: str, chain: str, stage: str | None, defines) -> None:
    """One line for a bad toolchain, target environment, stage or -D, before any work."""
    if chain not in TOOLCHAINS:
        raise ConfigError(f"check-shaders: --toolchain must be one of {', '.join(TOOLCHAINS)}, got {chain!r}")
    if chain == "cmeel":
        toolchain_version()  # not installed: the extra's one line, before any work
    if env not in TARGET_ENVS:
        raise ConfigError(f"check-shaders: --target-env must be one of {', '.join(TARGET_ENVS)}, got {env!r}")
    if stage is not None and stage not in STAGES:
        raise ConfigError(f"check-shaders: --stage must be one of {' '.join(STAGES)}, got {stage!r}")
    for d in defines:
        check_define(d)


def _open_device(report: Report, env: str, gpu, performance: bool, werror: bool):
    """The device, in a child process (shadercheck/driver.py: a driver crash ends a check, not
    the run): (it, the cache's name for it, None), or where it cannot be had (None, "no device",
    why no file meets a device)."""
    try:
        # a vulkan1.3 module needs a Vulkan 1.3 instance and device (and the features 1.3 modules use)
        api = (1, 3, 0) if env == "vulkan1.3" else (1, 2, 0)
        ctx = DriverProcess(gpu=gpu, api_version=api, performance=performance)
    except VkcloudsError as exc:
        report.note = f"driver checks skipped: {exc}"
        return None, "no device", f"not checked on this device: {exc}"
    report.device = ctx.device_name
    # (performance messages in or out, warnings as errors or not: a cached result holds what this run asked for)
    device_id = f"{ctx.device_name} {ctx.driver} {ctx.api_version}" + (" +performance" if performance else "") + (" werror" if werror else "")
    return ctx, device_id, None


def _run_checks(
    report: Report,
    work: list,
    env: str,
    ctx,
    device_id: str,
    jobs: int | None,
    use_cache: bool,
    use_device: bool,
    progress: bool,
    werror: bool = False,
    cfg: CheckConfig | None = None,
) -> None:
    """Compile (in parallel), check on the device, link and build pipelines; fills ``report`` and
    each job of ``work``, whose ``finished`` says how far an interrupted run got."""
    tools = tool_versions(work[0].toolchain if work else "system")
    if any(j.language != "glsl" for j in work):
        tools += "\n" + slang_version()
    root = cache_root() if use_cache else None
    todo = []
    for j in work:
        j.key = job_key(j, env, tools, device_id)
        hit = _cache_get(root, j.key) if root else None
        if hit is not None:
            j.diagnostics, j.spirv = [_relabelled(d, j) for d in hit["diagnostics"]], hit["spirv"]
            j.not_checked = hit["not_checked"].replace(SELF, str(j.path)) if hit.get("not_checked") else None
            j.cached = j.finished = True
        else:
            todo.append(j)
    report.cached = len(work) - len(todo)
    with tempfile.TemporaryDirectory(prefix="vkclouds-check-") as tmp:
        workers = max(1, jobs or os.cpu_count() or 1)

        def compile_one(j: Job, i: int) -> None:
            _compile_job(j, env, Path(tmp), i)
            j.compiled = True
            j.finished = ctx is None  # with a device, it is finished once the device has seen it

        pool = ThreadPoolExecutor(max_workers=workers)
        tools_may_run()
        try:
            futures = [pool.submit(compile_one, j, i) for i, j in enumerate(todo)]
            for f in bar(futures, total=len(futures), desc="shaders", unit="file") if progress else futures:
                f.result()
            pool.shutdown()
        except BaseException:
            # Ctrl-C, SIGTERM or a bug: drop the queue and kill the tool runs in flight, so the
            # workers end now rather than after every queued file
            pool.shutdown(wait=False, cancel_futures=True)
            stop_tools()
            close_slang()  # (a compile in flight ends with its child)
            pool.shutdown(wait=True)
            raise
        finally:
            tools_may_run()
            close_slang()
    for j in todo:
        if ctx is not None and j.ok and j.spirv:
            _device_job(j, ctx, werror)
        j.finished = True
        if root and j.key and not j.unsettled:  # a crash or a hang is checked again next run
            _cache_put(root, j.key, j)
    programs = link_programs(work, cfg)
    report.programs = len(programs)
    in_program = {id(j) for stages in programs for j in stages.values()}
    report.alone = len({j.path for j in work if j.stage in PIPELINE_ORDER and id(j) not in in_program})
    if use_device:
        report.pipelines = _device_pipelines(work, programs, ctx, root, werror)


_STAGE_BITS = {
    "VERTEX": "vert",
    "TESSELLATION_CONTROL": "tesc",
    "TESSELLATION_EVALUATION": "tese",
    "GEOMETRY": "geom",
    "FRAGMENT": "frag",
    "COMPUTE": "comp",
    "TASK_EXT": "task",
    "MESH_EXT": "mesh",
    "RAYGEN_KHR": "rgen",
    "ANY_HIT_KHR": "rahit",
    "CLOSEST_HIT_KHR": "rchit",
    "MISS_KHR": "rmiss",
    "INTERSECTION_KHR": "rint",
    "CALLABLE_KHR": "rcall",
}
_STAGE_BIT = re.compile(r"VK_SHADER_STAGE_([A-Z_]+?)_BIT")
_P_STAGES = re.compile(r"pStages\[(\d+)\]")


def blamed_stage(msg: str, stages: list):
    """The stage a pipeline's message is about, where it names one (VK_SHADER_STAGE_FRAGMENT_BIT,
    pStages[1]); None when it names none (the first stage then carries it)."""
    m = _STAGE_BIT.search(msg)
    if m and m.group(1) in _STAGE_BITS:
        return next((j for j in stages if j.stage == _STAGE_BITS[m.group(1)]), None)
    m = _P_STAGES.search(msg)
    if m and int(m.group(1)) < len(stages):
        return stages[int(m.group(1))]
    return None


def ray_tracing_groups(jobs: list) -> list[list]:
    """The ray-tracing pipelines check-shaders builds: per folder and variant, every ray-tracing
    shader of the folder (ray generation, miss and callable shaders one group each, the hit
    shaders of one stem one hit group), where the folder has a ray-generation shader. Samples
    name them by role (raygen.rgen, miss.rmiss, closesthit.rchit), so the folder is the program."""
    by_folder: dict[Path, dict[Path, dict[tuple, Job]]] = {}
    for j in jobs:
        if j.stage in RAY_STAGES:
            by_folder.setdefault(j.path.parent.resolve(), {}).setdefault(j.path, {})[j.variant] = j
    groups = []
    for files in by_folder.values():
        for v in dict.fromkeys(v for per in files.values() for v in per):
            pick = [per.get(v) or (next(iter(per.values())) if len(per) == 1 else None) for per in files.values()]
            group = sorted((j for j in pick if j is not None), key=lambda j: (RAY_STAGES.index(j.stage), j.path.name))
            if any(j.stage == "rgen" for j in group):
                groups.append(group)
    return groups


def _device_pipelines(work: list, programs: list[dict], ctx, root: Path | None, werror: bool = False) -> int:
    """Every program whose stages compiled and linked becomes a real pipeline on the device:
    graphics (vert ... frag), mesh (task, mesh, frag; a mesh shader alone too) and ray tracing
    (ray_tracing_groups). Problems go to the first stage's job; results are cached like a file's.
    Returns how many pipelines were checked."""
    in_program = {id(j) for p in programs for j in p.values()}
    todo = [("graphics", [p[s] for s in PIPELINE_ORDER if s in p]) for p in programs if ("vert" in p and "frag" in p) or "mesh" in p]
    todo += [("graphics", [j]) for j in work if j.stage == "mesh" and id(j) not in in_program]
    todo += [("ray tracing", g) for g in ray_tracing_groups(work)]
    checked = 0
    for kind, stages in todo:
        if not all(j.ok and j.spirv and not j.not_checked for j in stages):
            continue  # a stage with errors has them already; one the device cannot run says so
        first = stages[0]
        names = "+".join(j.path.name for j in stages)
        tag = f"[{first.label}] " if first.label else ""
        # the stages' names too: a program's messages name its files
        key = hashlib.sha256((f"{kind} program\1{names}\1" + "\1".join(sorted(j.key for j in stages))).encode()).hexdigest()
        hit = _cache_get(root, key, "program") if root else None
        if hit is not None:
            problems = hit["problems"]
        elif ctx is None:
            continue
        elif kind == "graphics":
            problems = ctx.check("graphics", {j.stage: j.spirv for j in stages}, names)
        else:
            problems = ctx.check("ray tracing", [(j.stage, program_stem(j.path), j.spirv) for j in stages], names)
        if hit is None and root and not unsettled(problems):
            _cache_put_raw(root, key, {"problems": problems})
        if not never_ran(problems):
            checked += 1  # built (or refused by the driver); one that crashed or hung was not
        for msg in problems:
            if msg.startswith("not checked on this device"):  # a device limit the shader needs more than: a note
                for j in stages:
                    j.not_checked = j.not_checked or f"{msg} (the {kind} pipeline {names})"
                continue
            if msg.startswith("the push-constant block") and any(msg in d.message for j in stages for d in j.diagnostics):
                continue  # the stage's own module check said it already
            own = msg.startswith((CRASHED, HUNG))  # they name the pipeline themselves
            blamed = blamed_stage(msg, stages) or first  # the stage the message names, else the first
            path, line = driver_line(blamed, msg) if blamed is not first or "%" in msg else (str(blamed.path), 1)
            d = Diagnostic(path, line, driver_severity(msg, werror), f"{tag}{msg}" if own else f"{tag}the {kind} pipeline {names}: {msg}", "driver")
            if d not in blamed.diagnostics:
                blamed.diagnostics.append(d)
    return checked
