"""`vkclouds check-shaders` output in the formats CI systems read: text (``path:line:col:
severity: message``), json, GitHub workflow commands, SARIF 2.1.0 (GitHub code scanning) and
JUnit XML (one testcase per file and variant). Each function returns the whole document; the
summary line is the caller's to print last."""

from __future__ import annotations

import json
import os
from pathlib import Path
from urllib.parse import quote
from xml.etree import ElementTree as ET

from vkclouds._version import __version__
from vkclouds.extras import need

FORMATS = ("text", "json", "github", "sarif", "junit")
RULES = {
    "compile": "GLSL does not compile (glslangValidator)",
    "spirv-val": "SPIR-V does not validate (spirv-val)",
    "link": "stage interfaces do not match",
    "driver": "the Vulkan driver or validation layer rejects it",
    "check": "the file cannot be checked (unreadable, not UTF-8, an #include cycle)",
}


def text(report) -> str:
    return "".join(f"{d}\n" for d in report.diagnostics)


def as_json(report) -> str:
    files = [
        {
            "path": str(j.path),
            "stage": j.stage,
            "variant": j.label,
            "ok": j.ok,
            "cached": j.cached,
            "not_checked": j.not_checked,
            "diagnostics": [d.as_dict() for d in j.diagnostics],
        }
        for j in report.jobs
    ]
    return (
        json.dumps(
            {
                "ok": not report.failed and not report.interrupted,
                "interrupted": report.interrupted,
                "checked": len(report.jobs),
                "passed": len(report.jobs) - len(report.failed),
                "failed": len(report.failed),
                "device": report.device,
                "note": report.note,
                "target_env": report.target_env,
                "toolchain": report.toolchain,
                "programs_linked": report.programs,
                "pipelines_built": report.pipelines,
                "skipped_includes": report.includes,
                "skipped_other": report.other,
                "cached": report.cached,
                "summary": report.summary(),
                "files": files,
            },
            indent=2,
        )
        + "\n"
    )


def _escape_data(s: str) -> str:
    return s.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _escape_property(s: str) -> str:
    return _escape_data(s).replace(":", "%3A").replace(",", "%2C")


GITHUB_PER_FILE = 10  # annotations a file gets; GitHub shows only so many a step, so a broken file must not hide the others


def github(report) -> str:
    """Workflow commands: each diagnostic becomes an annotation on its file and line, errors
    first, at most GITHUB_PER_FILE a file; a file with more gets one more annotation saying how
    many more (the text format, or --format json, has them all)."""
    out = []
    by_file: dict[str, list] = {}
    root = _root(report)
    for d in report.diagnostics:  # GitHub places an annotation by its path in the repository: the working folder
        by_file.setdefault(_relative_path(d.path, root), []).append(d)
    for path, diags in by_file.items():
        diags = sorted(diags, key=lambda d: d.severity != "error")  # stable: errors first, each in its order
        for d in diags[:GITHUB_PER_FILE]:
            kind = "error" if d.severity == "error" else "warning"
            props = [f"file={_escape_property(path)}", f"line={d.line}"]
            if d.column:
                props.append(f"col={d.column}")
            props.append(f"title={_escape_property('check-shaders ' + d.step)}")
            out.append(f"::{kind} {','.join(props)}::{_escape_data(d.message)}\n")
        rest = diags[GITHUB_PER_FILE:]
        if rest:
            errors = sum(1 for d in rest if d.severity == "error")
            kind = "error" if errors else "warning"
            what = f"{len(rest)} more diagnostic(s) ({errors} error(s)) in this file: see the job's log or --format json"
            out.append(f"::{kind} file={_escape_property(path)},line=1,title={_escape_property('check-shaders')}::{_escape_data(what)}\n")
    return "".join(out)


def _root(report) -> Path:
    """The folder the CI formats' paths are relative to: --source-root, else the working folder."""
    return Path(getattr(report, "source_root", None) or Path.cwd()).resolve()


def _inside(path: str, root: Path) -> str | None:
    """``path`` relative to ``root`` (posix), or None for a file outside it; "a/../b" taken as b."""
    p = Path(os.path.normpath(os.path.abspath(path)))
    for cand in (p, p.resolve()):  # as named, or through the links on its way
        try:
            return cand.relative_to(root).as_posix()
        except ValueError:
            continue
    return None


def _relative_path(path: str, root: Path) -> str:
    """A path for an annotation: relative to ``root``, or absolute (normalised) outside it."""
    rel = _inside(path, root)
    return rel if rel is not None else os.path.normpath(os.path.abspath(path))


def _uri(path: str, root: Path) -> tuple[str, str | None]:
    """(a URI reference relative to ``root`` under %SRCROOT%, percent-encoded: a space, # or % in
    a name stays a name; or an absolute file URI with no base id, for a file outside it)."""
    rel = _inside(path, root)
    if rel is not None:
        return quote(rel), "%SRCROOT%"
    return Path(os.path.normpath(os.path.abspath(path))).as_uri(), None


def sarif(report) -> str:
    """SARIF 2.1.0, built with Microsoft's SARIF object model (sarif-om, generated from the
    official schema): one run, a rule per check step, a result per diagnostic; paths relative to
    the report's ``source_root`` (--source-root; default the working directory, the repository
    root in CI) under %SRCROOT%."""
    om = need("sarif_om", "check-shaders --format sarif")
    to_json = need("jschema_to_python.to_json", "check-shaders --format sarif").to_json

    root = _root(report)
    results = []
    for d in report.diagnostics:
        region = om.Region(start_line=max(1, d.line), start_column=d.column or None)
        uri, base = _uri(d.path, root)
        where = om.PhysicalLocation(artifact_location=om.ArtifactLocation(uri=uri, uri_base_id=base), region=region)
        results.append(
            om.Result(
                rule_id=d.step,
                level="error" if d.severity == "error" else "warning",
                message=om.Message(text=d.message),
                locations=[om.Location(physical_location=where)],
            )
        )
    rules = [om.ReportingDescriptor(id=k, short_description=om.MultiformatMessageString(text=v)) for k, v in RULES.items()]
    run = om.Run(
        tool=om.Tool(driver=om.ToolComponent(name="vkclouds check-shaders", version=__version__, rules=rules)),
        original_uri_base_ids={"%SRCROOT%": om.ArtifactLocation(uri=root.as_uri() + "/")},
        invocations=[om.Invocation(execution_successful=True)],
        results=results,
    )
    log = om.SarifLog(version="2.1.0", schema_uri="https://json.schemastore.org/sarif-2.1.0.json", runs=[run])
    return to_json(log) + "\n"


def junit(report) -> str:
    """JUnit XML: a testsuite of one testcase per file and variant, failed by its errors, skipped
    (``<skipped message=...>``) where the device could not check it."""
    suite = ET.Element(
        "testsuite",
        name="check-shaders",
        tests=str(len(report.jobs)),
        failures=str(len(report.failed)),
        errors="0",
        skipped=str(sum(1 for j in report.jobs if j.not_checked and j.ok)),
    )
    for j in report.jobs:
        name = j.path.name + (f" [{j.label}]" if j.label else "")
        case = ET.SubElement(suite, "testcase", classname=os.path.dirname(str(j.path)).replace(os.sep, ".") or ".", name=name)
        errors = [d for d in j.diagnostics if d.severity == "error"]
        if errors:
            f = ET.SubElement(case, "failure", message=errors[0].message, type=errors[0].step)
            f.text = "\n".join(str(d) for d in j.diagnostics)
        elif j.not_checked:
            # counted in the suite's skipped="N": each such case carries its <skipped/> (JUnit's schema)
            ET.SubElement(case, "skipped", message=j.not_checked)
    root = ET.Element("testsuites", name="vkclouds check-shaders", tests=suite.get("tests"), failures=suite.get("failures"))
    root.append(suite)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


WRITERS = {"text": text, "json": as_json, "github": github, "sarif": sarif, "junit": junit}
