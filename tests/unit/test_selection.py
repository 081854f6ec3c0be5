"""Device selection (vkclouds/gpu/selection.py) on fake devices: the reasons a device falls
short, per caller and per command, and the one rule Context and `vkclouds devices` pick by."""

from __future__ import annotations

import pytest

from vkclouds.errors import DeviceUnsuitable, NoVulkanDriver
from vkclouds.gpu.selection import (
    ANY,
    RENDER,
    DeviceFacts,
    Requirements,
    choose,
    draw_path_for,
    enabled_features,
    lacks,
    noise_requirements,
    survey,
    vk_make_version,
)

V12 = vk_make_version(1, 2, 0)


FULL = frozenset({"tessellationShader", "shaderStorageImageWriteWithoutFormat", "multiDrawIndirect", "drawIndirectCount", "geometryShader"})


FORMATS = frozenset({"r8", "r16f", "rgba16f"})


def device(index, name, kind, features=FULL, formats=FORMATS, api=V12, queue=0, extensions=frozenset()):
    return DeviceFacts(index, name, kind, "fake 1.0", api, frozenset(features), frozenset(extensions), frozenset(formats), queue)


LAVAPIPE = device(0, "llvmpipe (LLVM 15.0.6, 256 bits)", "CPU")


GPU = device(1, "NVIDIA H100 80GB HBM3", "DISCRETE_GPU")


def test_the_best_usable_device_wins():
    assert choose(survey([LAVAPIPE, GPU], RENDER), "render").name == GPU.name
    # a GPU without tessellation cannot render: lavapipe renders, the GPU still checks shaders
    no_tess = device(1, "Old GPU", "DISCRETE_GPU", FULL - {"tessellationShader"})
    reports = survey([LAVAPIPE, no_tess], RENDER)
    assert reports[1].reasons == ["no tessellationShader"]
    assert choose(reports, "render").name == LAVAPIPE.name
    assert choose(survey([LAVAPIPE, no_tess], ANY), "any").name == "Old GPU"
    # equals: the first
    twins = [device(0, "A", "INTEGRATED_GPU"), device(1, "B", "INTEGRATED_GPU")]
    assert choose(survey(twins, RENDER), "render").name == "A"


def test_reasons_in_the_order_a_user_fixes_them():
    old = device(2, "Ancient", "INTEGRATED_GPU", frozenset(), frozenset(), api=vk_make_version(1, 1, 0), queue=None)
    assert lacks(old, RENDER) == [
        "Vulkan 1.1.0 < 1.2",
        "no graphics+compute queue",
        "no shaderStorageImageWriteWithoutFormat",
        "no tessellationShader",
        "r16f not usable as a storage+sampled image",
    ]
    assert lacks(GPU, Requirements("rt", extensions=("VK_KHR_ray_query",))) == ["no VK_KHR_ray_query"]
    assert lacks(GPU, noise_requirements("rgba32f")) == ["rgba32f not usable as a storage+sampled image"]


def test_per_command_reports():
    commands = {"capture": RENDER, "bench noise": noise_requirements("r8"), "check-shaders": ANY}
    no_r8 = device(0, "X", "DISCRETE_GPU", formats=FORMATS - {"r8"})
    (r,) = survey([no_r8], ANY, commands)
    assert r.usable and r.commands == {"capture": [], "bench noise": ["r8 not usable as a storage+sampled image"], "check-shaders": []}
    assert "cannot run bench noise (r8 not usable" in r.commands_line() and "draws: indirect count" in r.commands_line()


def test_errors_say_why():
    with pytest.raises(NoVulkanDriver):
        choose([], "render")
    with pytest.raises(DeviceUnsuitable, match=r"no Vulkan device matches --gpu 'amd' \(devices: llvmpipe .*NVIDIA H100 80GB HBM3\)"):
        choose(survey([LAVAPIPE, GPU], RENDER), "render", "amd")
    with pytest.raises(DeviceUnsuitable, match="no Vulkan device can run render: .*Old.*no tessellationShader"):
        choose(survey([device(0, "Old", "CPU", FULL - {"tessellationShader"})], RENDER), "render")
    assert choose(survey([LAVAPIPE, GPU], RENDER), "render", "LLVMPIPE").name == LAVAPIPE.name  # case-insensitive


def test_optional_features_enabled_where_offered():
    assert enabled_features(LAVAPIPE, RENDER) >= {"tessellationShader", "shaderStorageImageWriteWithoutFormat", "drawIndirectCount"}
    bare = device(0, "Bare", "CPU", {"tessellationShader", "shaderStorageImageWriteWithoutFormat"})
    assert enabled_features(bare, RENDER) == {"tessellationShader", "shaderStorageImageWriteWithoutFormat"}
    assert draw_path_for(enabled_features(bare, RENDER)) == "single"
    assert draw_path_for({"multiDrawIndirect"}) == "multi" and draw_path_for(enabled_features(GPU, RENDER)) == "count"


def test_a_caller_may_need_a_newer_vulkan():
    from dataclasses import replace

    need13 = replace(ANY, name="Vulkan 1.3 modules", api_version=(1, 3, 0))
    assert lacks(GPU, need13) == ["Vulkan 1.2.0 < 1.3"]
    assert lacks(device(0, "New", "DISCRETE_GPU", api=vk_make_version(1, 3, 250)), need13) == []
    assert (need13 | RENDER).api_version == (1, 3, 0)
