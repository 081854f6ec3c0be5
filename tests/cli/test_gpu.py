"""The GPU layer on lavapipe: device choice, object ownership, limits, upload/readback, pipelines."""

from __future__ import annotations

import pytest
from support import assert_one_line_error, cli

from vkclouds.errors import DeviceLimitError, DeviceUnsuitable
from vkclouds.gpu import Context, live_objects


def test_device_choice_and_devices_command(ctx):
    assert ctx.report.usable and "tessellationShader" in ctx.features
    proc = cli("devices")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    chosen = [ln for ln in lines if "<- chosen" in ln]
    assert len(chosen) == 1 and ctx.device_name in chosen[0] and ": usable" in chosen[0] and "Vulkan 1." in chosen[0]


def test_gpu_env_var_is_used_by_the_cli(tmp_path):
    proc = cli("noise", "-o", tmp_path / "never.npy", "--size", "8", "--cells", "2", env={"VKCLOUDS_GPU": "nonesuch"})
    assert_one_line_error(proc, 2, ["nonesuch"])
    assert not (tmp_path / "never.npy").exists()


def test_missing_driver_is_one_line_naming_the_packages(tmp_path):
    env = {"VK_ICD_FILENAMES": str(tmp_path / "missing_icd.json"), "VK_DRIVER_FILES": str(tmp_path / "missing_icd.json")}
    for args in (["devices"], ["noise", "-o", tmp_path / "x.npy", "--size", "8", "--cells", "2"]):
        line = assert_one_line_error(cli(*args, env=env), 2, ["mesa-vulkan-drivers", "libvulkan1"])
        assert "driver" in line
    assert not (tmp_path / "x.npy").exists()


def test_image_beyond_device_limit_is_refused_before_allocating(ctx, tmp_path):
    lim = ctx.limits.maxImageDimension3D
    before = live_objects()
    from vkclouds.gpu import volume_image

    with pytest.raises(DeviceLimitError, match=f"exceeds maxImageDimension3D {lim}"):
        volume_image(ctx, lim + 1, "r8")
    with pytest.raises(DeviceLimitError, match="exceeds the device-local heap|exceeds maxResourceSize"):
        volume_image(ctx, lim, "rgba32f")  # 4096^3 * 16 bytes = 1 TiB
    assert live_objects() == before
    proc = cli("noise", "-o", tmp_path / "big.npy", "--size", lim + 1)
    assert_one_line_error(proc, 2, ["noise.size", str(lim)])


def test_requirements_come_from_the_caller():
    """A device is refused only for what the caller needs: here a feature llvmpipe lacks
    (sparseBinding) refuses it for that caller, while check-shaders' ANY takes it; `devices`
    says per command what a device can run."""
    from vkclouds.gpu.context import list_devices
    from vkclouds.gpu.selection import ANY, Requirements
    from vkclouds.jobs import COMMANDS

    with pytest.raises(DeviceUnsuitable, match="no Vulkan device can run sparse: .*no sparseBinding"):
        Context(validation=True, requirements=Requirements("sparse", ("sparseBinding",)))
    with Context(validation=True, requirements=ANY) as c:
        assert c.requirements is ANY
    reports = list_devices(ANY, COMMANDS)
    assert all(set(r.commands) == {"capture", "view", "bench render", "noise", "bench noise", "check-shaders"} for r in reports)
    assert all(r.commands["check-shaders"] == [] for r in reports if r.usable)
    proc = cli("devices")
    lines = proc.stdout.splitlines()
    assert any(ln.startswith("    runs ") and "check-shaders" in ln for ln in lines), proc.stdout
