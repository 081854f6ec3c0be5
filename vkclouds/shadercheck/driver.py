"""check-shaders' driver checks in a child process: a shader module or pipeline that crashes
the driver (a SIGBUS or SIGSEGV inside vkCreateGraphicsPipelines) kills the child, not the run.
The parent sends one check at a time and, when the child dies, reports that check as one
diagnostic ("the driver crashed (SIGBUS) creating the pipeline a.vert+a.frag") and starts a
fresh child for the next. A crashed check is tried once more in a fresh child first: a crash
that does not come back is a warning ("crashed once ..., then passed on a retry"). A check that
gets no answer in DRIVER_TIMEOUT_S is a hang: the child is killed and the check says so.
Crashes and hangs are never cached (unsettled()): the next run checks again.

The child is ``python -c 'from vkclouds.shadercheck.driver import serve; serve()'``; requests
and answers are length-prefixed pickles over its stdin and stdout. For tests,
$VKCLOUDS_CHECK_CRASH_ON makes the child kill itself with SIGBUS on the check whose label
contains that text (a driver crash on demand); with $VKCLOUDS_CHECK_CRASH_ONCE naming a file
that does not exist yet, only the first such check crashes (the child makes the file);
$VKCLOUDS_CHECK_HANG_ON makes it hang on such a check, after writing .hanging beside the file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

from vkclouds.errors import VkcloudsError
from vkclouds.gpu import Context
from vkclouds.gpu.check import driver_check, program_check, ray_tracing_check
from vkclouds.gpu.selection import ANY
from vkclouds.shadercheck.ipc import receive as _receive
from vkclouds.shadercheck.ipc import send as _send

CRASHED = "the driver crashed"
HUNG = "the driver did not answer"
RETRIED = "the driver crashed once"  # a warning: the retry passed


def unsettled(problems) -> bool:
    """Whether a check's problems hold a crash or a hang, which must not be cached."""
    return any(p.startswith((CRASHED, HUNG)) for p in problems)


def never_ran(problems) -> bool:
    """Whether the check ended in a crash or a hang (not one that passed on its retry)."""
    return any(p.startswith((CRASHED, HUNG)) and not p.startswith(RETRIED) for p in problems)


DRIVER_TIMEOUT_S = 120.0
_WHAT = {"module": "creating the shader module", "graphics": "creating the pipeline", "ray tracing": "creating the ray-tracing pipeline"}


class DriverProcess:
    """The device of a check-shaders run, in a child process: ``device_name``, ``driver``,
    ``api_version``, ``shader_extensions`` and ``device_extensions`` from the child's Context;
    ``check(kind, payload, label)`` -> the problems (strings) of one module or pipeline."""

    def __init__(self, *, gpu: str | None, api_version: tuple, performance: bool):
        self.options = {"gpu": gpu, "api_version": api_version, "performance": performance}
        self.proc = None
        self.crashes = 0
        hello = self._start()
        self.device_name, self.driver, self.api_version = hello["device_name"], hello["driver"], hello["api_version"]
        self.shader_extensions = set(hello["shader_extensions"])
        self.device_extensions = set(hello["device_extensions"])
        self.features = set(hello["features"])  # every feature enabled on the child's device
        self.api = tuple(hello["api"])

    def _start(self) -> dict:
        code = "from vkclouds.shadercheck.driver import serve; serve()"
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        _send(self.proc.stdin, self.options)
        try:
            hello = _receive(self.proc.stdout.fileno(), DRIVER_TIMEOUT_S)
        except TimeoutError:
            hello = None
        if hello is None:
            self.close()
            raise VkcloudsError("the driver check process ended before it opened a device")
        if "error" in hello:
            self.close()
            raise VkcloudsError(hello["error"])
        return hello

    def check(self, kind: str, payload, label: str) -> list[str]:
        """One module (``kind`` "module", payload its SPIR-V), graphics pipeline ("graphics", stage
        -> SPIR-V) or ray-tracing pipeline ("ray tracing", [(stage, group, SPIR-V)]); a crash is
        tried once more in a fresh child."""
        first = self._check_once(kind, payload, label)
        if not first or not first[0].startswith(CRASHED):
            return first
        again = self._check_once(kind, payload, label)
        if again and again[0].startswith(CRASHED):
            return again
        how = first[0][len(CRASHED) :].split(")", 1)[0] + ")"
        return [f"{RETRIED}{how} {_WHAT[kind]} {label}, then passed on a retry", *again]

    def _check_once(self, kind: str, payload, label: str) -> list[str]:
        if self.proc is None:
            self._start()
        try:
            _send(self.proc.stdin, (kind, payload, label))
            answer = _receive(self.proc.stdout.fileno(), DRIVER_TIMEOUT_S)
        except TimeoutError:
            self.close()
            return [f"{HUNG} in {DRIVER_TIMEOUT_S:g} s {_WHAT[kind]} {label} (a hang: the check was stopped)"]
        except (BrokenPipeError, OSError):
            answer = None
        if answer is None:  # the child died: the driver crashed on this check
            rc = self.proc.wait()
            self.proc = None
            self.crashes += 1
            how = signal.Signals(-rc).name if rc < 0 and -rc in signal.Signals._value2member_map_ else f"exit status {rc}"
            return [f"{CRASHED} ({how}) {_WHAT[kind]} {label}"]
        return answer

    def close(self) -> None:
        proc, self.proc = self.proc, None
        if proc is None:
            return
        try:
            proc.stdin.close()
        except OSError:
            pass
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def serve() -> None:
    """The child: open the Context the parent asked for, say what it is, then answer checks."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # nothing else may write to the answers' stream
    fd = sys.stdin.fileno()
    opts = _receive(fd)
    api = tuple(opts["api_version"])
    need = replace(ANY, name=f"Vulkan {api[0]}.{api[1]} modules", api_version=api)
    try:
        ctx = Context(
            validation=True, gpu=opts["gpu"], requirements=need, every_feature=True, performance_warnings=opts["performance"], api_version=api
        )
    except VkcloudsError as exc:
        _send(out, {"error": str(exc)})
        return
    ctx.log_validation = False
    _send(
        out,
        {
            "device_name": ctx.device_name,
            "driver": ctx.report.driver,
            "api_version": ctx.report.api_version,
            "shader_extensions": sorted(ctx.shader_extensions),
            "device_extensions": sorted(ctx.device_extensions()),
            "features": sorted(ctx.features),
            "api": list(ctx.api_version),
        },
    )
    crash_on = os.environ.get("VKCLOUDS_CHECK_CRASH_ON")
    crash_once = os.environ.get("VKCLOUDS_CHECK_CRASH_ONCE")
    hang_on = os.environ.get("VKCLOUDS_CHECK_HANG_ON")
    checks = {"module": driver_check, "graphics": program_check, "ray tracing": ray_tracing_check}
    try:
        while (request := _receive(fd)) is not None:
            kind, payload, label = request
            if crash_on and crash_on in label and not (crash_once and os.path.exists(crash_once)):
                if crash_once:
                    open(crash_once, "w").close()
                os.kill(os.getpid(), signal.SIGBUS)
            if hang_on and hang_on in label:  # a hang on demand: says so beside the file, then sleeps
                open(os.path.join(os.path.dirname(label), ".hanging"), "w").close()
                time.sleep(DRIVER_TIMEOUT_S * 2)
            _send(out, checks[kind](ctx, payload, label))
    finally:
        ctx.close(check=False)
