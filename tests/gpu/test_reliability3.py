"""Reliability, third round: resumed sequences that trust only whole frames, encode's gaps,
a Renderer shared by threads, check-shaders stopping when told, damaged caches."""

from __future__ import annotations

import threading

import numpy as np
import pytest


# ---------------------------------------------------------------- a Renderer shared by threads
def test_one_renderer_from_two_threads_gives_each_frame_its_own_pixels(ctx):
    import vkclouds
    from vkclouds.api import Renderer

    times = [i * 0.37 for i in range(12)]
    with Renderer(ctx=ctx, width=32, height=18, msaa=1) as r:
        want = {t: r.render(time=t) for t in times}
        assert len({w.tobytes() for w in want.values()}) == len(times), "frames at different times differ"
        got: dict[float, list] = {t: [] for t in times}
        errors = []

        def worker(ts):
            try:
                for t in ts:
                    got[t].append(r.render(time=t))
            except BaseException as exc:  # noqa: BLE001 (reported below)
                errors.append(exc)

        threads = [threading.Thread(target=worker, args=(times,)), threading.Thread(target=worker, args=(times[::-1],))]
        for th in threads:
            th.start()
        for th in threads:
            th.join(120)
        assert not errors, errors
        for t in times:
            assert len(got[t]) == 2 and all(np.array_equal(g, want[t]) for g in got[t]), t
    assert isinstance(vkclouds.Renderer, type)


def test_close_while_another_thread_renders_waits_then_refuses(ctx):
    from vkclouds.api import Renderer
    from vkclouds.errors import RendererClosed

    r = Renderer(ctx=ctx, width=32, height=18, msaa=1)
    rendered, outcome = [], []
    started = threading.Event()

    def worker():
        try:
            while True:
                rendered.append(r.render(time=len(rendered) * 0.1))
                started.set()
        except RendererClosed as exc:
            outcome.append(str(exc))
        except BaseException as exc:  # noqa: BLE001 (reported below)
            outcome.append(exc)
            started.set()

    th = threading.Thread(target=worker)
    th.start()
    assert started.wait(60)
    r.close()
    th.join(60)
    assert not th.is_alive()
    assert len(outcome) == 1 and isinstance(outcome[0], str) and "closed" in outcome[0], outcome
    assert all(f.shape == (18, 32, 4) for f in rendered)
    with pytest.raises(RendererClosed, match="closed"):
        r.render()
    r.close()  # idempotent


# ---------------------------------------------------------------- the Python API's errors, as the probe tried them
@pytest.mark.parametrize(
    "kwargs,contains",
    [
        ({"camera": "abc"}, "camera must be three numbers"),
        ({"yaw": "x"}, "yaw must be a number"),
        ({"preset": 123}, "preset must be"),
        ({"overrides": {5: 1}}, "a key is a parameter's name"),
        ({"gpu": 5}, "gpu must be"),
        ({"width": 32.5}, "width must be an integer"),
    ],
)
def test_the_apis_wrong_types_are_its_own_errors(kwargs, contains):
    import vkclouds
    from vkclouds.errors import ConfigError

    with pytest.raises(ConfigError, match=contains):
        vkclouds.render(**{"width": 16, "height": 9, "msaa": 1, **kwargs})


def test_numpy_numbers_are_numbers(ctx):
    from vkclouds.api import Renderer

    with Renderer(ctx=ctx, width=np.int64(16), height=np.int32(9), msaa=np.int8(1)) as r:
        img = r.render(
            time=np.float32(1.5),
            camera=np.array([0.0, 20.0, 0.0]),
            yaw=np.float64(10),
            pitch=np.int16(-20),
            overrides={"clouds.displacement": np.float32(8)},
        )
    assert img.shape == (9, 16, 4)


def test_ctrl_c_while_a_command_buffer_is_made_is_a_keyboard_interrupt(ctx, monkeypatch):
    """Ctrl-C (or SIGTERM, which the CLI raises as an exception) between allocating a command
    buffer and making its fence: the half-made buffer is freed and the interrupt goes on, not an
    AttributeError of its close() (CI saw `vkclouds: internal error: ... no attribute
    'submitted'` for a Ctrl-C during a video, exit 1 instead of 130)."""
    from vkclouds.gpu import commands, live_objects

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    before = live_objects()
    monkeypatch.setattr(commands, "Fence", interrupted)
    with pytest.raises(KeyboardInterrupt):
        commands.CommandBuffer(ctx, "a buffer being interrupted")
    assert live_objects() == before  # the command buffer was freed
