"""Property-based fuzzing (Hypothesis) of everything that turns user text into a config: `--set`,
presets (as parsed TOML and as raw text), and the CLI's number and coordinate flags. Any input
gives a valid config or a ConfigError (one line for the user), never another exception, and a
config that validates holds only finite numbers."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.fuzz import ANY, examples


@settings(max_examples=examples(25), deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(args=st.fixed_dictionaries({}, optional={"time": ANY, "camera": ANY, "yaw": ANY, "pitch": ANY, "overrides": ANY}))
def test_a_renderer_renders_or_raises_the_packages_error(ctx, args):
    """... and through a Renderer's render(): an image of its size, or the package's error."""
    import vkclouds
    from vkclouds.errors import VkcloudsError

    with vkclouds.Renderer(ctx=ctx, width=16, height=9, msaa=1) as r:
        try:
            img = r.render(**args)
        except VkcloudsError as exc:
            assert str(exc) and "\n" not in str(exc)
            return
    assert img.shape == (9, 16, 4)
