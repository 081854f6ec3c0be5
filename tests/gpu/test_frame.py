"""The frame as one declared list (vkclouds/renderer/clouds.py: FRAME_STEPS, Frame.steps): the
passes a renderer records, each with its name, its stage and its part of the record key; the
pass names, the timestamps and the record key are read off that list, and a client's tails
(the display's LUT, an AOV view, the panel) join it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vkclouds.config import Config, apply_overrides
from vkclouds.gpu import TimestampQueries
from vkclouds.gpu.commands import one_time_commands
from vkclouds.renderer.clouds import DEFERRED_STEPS, FRAME_STEPS, PASS_NAMES, record_frame
from vkclouds.renderer.scene import Scene


class Logged:
    """A step that records another one and logs its name."""

    def __init__(self, step, log):
        self.step, self.log = step, log
        self.name, self.stage = step.name, step.stage

    def key(self, frame):
        return self.step.key(frame)

    def record(self, cmd, frame):
        self.log.append(self.name)
        self.step.record(cmd, frame)

    def begin(self, cmd, target, frame):  # (an end step begins its render pass)
        self.step.begin(cmd, target, frame)


class Extra:
    """A draw step of a test's own: it records nothing but its name."""

    name, stage = "extra", "draw"

    def __init__(self, log):
        self.log = log

    def key(self, frame):
        return ("the extra step's key",)

    def record(self, cmd, frame):
        self.log.append(self.name)


@pytest.fixture
def scene(ctx):
    c = apply_overrides(Config(), ["render.width=96", "render.height=64", "render.msaa=1"]).validate()
    s = Scene.open(ctx, c)
    yield s, c
    s.close()


@pytest.mark.parametrize("shading", ["forward", "deferred"])
def test_the_frame_is_the_declared_list_and_everything_is_read_off_it(ctx, scene, shading):
    s, c = scene
    c = apply_overrides(c, [f"render.shading={shading}"]).validate()
    declared = FRAME_STEPS if shading == "forward" else DEFERRED_STEPS
    names = tuple(t.name for t in declared)
    frame = s.prepare(c)
    assert frame.path == shading
    assert [type(step) for step in frame.steps] == list(declared)
    assert frame.names == names and set(names) <= set(PASS_NAMES)
    ends = [step.name for step in frame.steps if step.stage == "end"]
    assert ends == (["finish"] if shading == "forward" else ["geometry", "finish"])
    # the record key: each step's part, by its name
    assert [name for name, _ in frame.record_key()] == list(names)
    assert frame.record_key() == s.prepare(c).record_key()  # (the same frame: the same commands)
    other = s.prepare(apply_overrides(c, ["background.count=3"]).validate())
    changed = [a[0] for a, b in zip(frame.record_key(), other.record_key(), strict=True) if a != b]
    assert changed == ["background"]
    frame = s.prepare(c)  # (the slot's uniforms: this frame's again)

    # a step added to the list is recorded in its place, timed, and keyed: nothing else changes
    log: list[str] = []
    steps = [Logged(step, log) for step in frame.steps]
    steps.insert(PASS_NAMES.index("sky"), Extra(log))
    extra = replace(frame, steps=tuple(steps))
    assert ("extra", ("the extra step's key",)) in extra.record_key()
    queries = TimestampQueries(ctx, len(extra.steps) + 1)
    try:
        with one_time_commands(ctx, "a frame with an extra step") as cmd:
            record_frame(cmd, s.target, extra, timestamps=queries)
        intervals = queries.intervals_ms(len(extra.steps) + 1)
    finally:
        queries.close()
    assert log == [name for name in extra.names if name not in ends]  # (an end step ends its render pass)
    assert len(intervals) == len(extra.names) and all(ms >= 0 for ms in intervals)
    # the frame it drew is the frame without the extra step
    with_extra = s.readback()[..., :3].astype(int)
    s.submit(frame)
    assert np.array_equal(with_extra, s.readback()[..., :3].astype(int))

    # the stages' order is the list's rule: no draw after the render pass's end
    with pytest.raises(ValueError, match="compute, draw, one end, tails"):
        record_frame(None, s.target, replace(frame, steps=(*frame.steps, Extra([]))))


def test_a_tail_joins_the_list(scene):
    """A client's tail (the display's LUT, an AOV view) comes after the render pass's end, and
    its key and name with it; the panel's step ("own") is named but not keyed."""
    s, c = scene
    frame = s.prepare(c)

    class Tail:
        name, stage = "a tail", "tail"

        def key(self, f):
            return (f.image,)

        def record(self, cmd, f):
            pass

    class Own:
        name, stage = "ui", "own"

        def key(self, f):
            return ()

    names = frame.names
    tailed = frame.with_tails(Tail(), None, Own(), image=2)
    assert tailed.names == (*names, "a tail", "ui")
    assert tailed.record_key() == (*frame.record_key(), ("a tail", (2,)))
    assert frame.names == names  # (the frame it came from is unchanged)
