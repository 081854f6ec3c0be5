#!/usr/bin/env python3
"""RSS of a whole vkclouds command over many frames, sampled from outside the process
(/proc/PID/status VmRSS twice a second), so native memory (driver, cffi) counts too.

    python benchmarks/rss_soak.py view --frames 10000          # the viewer, on a private Xvfb
    python benchmarks/rss_soak.py capture --frames 10000       # an mp4 animation
    python benchmarks/rss_soak.py view --frames 5000 --view 'ACES 2.0 - SDR 100 nits (Rec.709)' \
        --set light.time_of_day=6 --set light.day_speed=1          # the display pass and the day cycle

Prints one JSON object: the samples, RSS after warm-up (the first ``--warmup`` seconds), at the
end, the growth between them and the largest RSS seen. See benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from vkclouds.bench import provenance  # noqa: E402


def rss_kb(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def start_xvfb():
    r, w = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    buf = b""
    deadline = time.time() + 20
    while not buf.endswith(b"\n") and time.time() < deadline:
        if select.select([r], [], [], 1.0)[0]:
            chunk = os.read(r, 64)
            if not chunk:
                break
            buf += chunk
    os.close(r)
    if not buf.strip():
        proc.kill()
        sys.exit("rss_soak: Xvfb did not start")
    return proc, f":{buf.strip().decode()}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["view", "capture"])
    ap.add_argument("--frames", type=int, default=10000)
    ap.add_argument("--size", default="640x360", help="WIDTHxHEIGHT (default 640x360)")
    ap.add_argument("--msaa", type=int, default=1)
    ap.add_argument("--warmup", type=float, default=15.0, help="seconds before the reference sample (default 15)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed on to the command (repeatable)")
    ap.add_argument("--view", help="an OpenColorIO view, passed on (the display pass)")
    args = ap.parse_args()
    w, h = args.size.split("x")
    exe = [sys.executable, "-m", "vkclouds"]
    env = dict(os.environ)
    xvfb = None
    tmp = tempfile.mkdtemp(prefix="vkclouds-soak-")
    if args.what == "view":
        xvfb, env["DISPLAY"] = start_xvfb()
        cmd = [*exe, "view", "--frames", str(args.frames), "--fps-cap", "0", "--width", w, "--height", h, "--msaa", str(args.msaa), "--stats"]
    else:
        cmd = [
            *exe,
            "capture",
            "-o",
            os.path.join(tmp, "soak.mp4"),
            "--frames",
            str(args.frames),
            "--fps",
            "30",
            "--width",
            w,
            "--height",
            h,
            "--msaa",
            str(args.msaa),
        ]
    for item in args.set:
        cmd += ["--set", item]
    if args.view:
        cmd += ["--view", args.view]
    t0 = time.time()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    samples = []
    while proc.poll() is None:
        kb = rss_kb(proc.pid)
        if kb is not None:
            samples.append((round(time.time() - t0, 1), kb))
        time.sleep(0.5)
    out, err = proc.communicate()
    if xvfb is not None:
        xvfb.terminate()
    shutil.rmtree(tmp, ignore_errors=True)
    if proc.returncode != 0:
        sys.exit(f"rss_soak: {' '.join(cmd)} exited {proc.returncode}: {err.strip()}")
    ref = next((kb for t, kb in samples if t >= args.warmup), samples[0][1])
    end = samples[-1][1]
    print(
        json.dumps(
            {
                **provenance(program="python benchmarks/rss_soak.py"),  # the commit measured, the host, the date
                "measured": " ".join(cmd[2:]),
                "frames": args.frames,
                "seconds": round(time.time() - t0, 1),
                "rss_after_warmup_mb": round(ref / 1024, 1),
                "rss_end_mb": round(end / 1024, 1),
                "growth_mb": round((end - ref) / 1024, 2),
                "rss_max_mb": round(max(kb for _, kb in samples) / 1024, 1),
                "stdout": out.strip().splitlines()[-2:],
                "samples_mb": [(t, round(kb / 1024, 1)) for t, kb in samples[::20]],
            },
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
