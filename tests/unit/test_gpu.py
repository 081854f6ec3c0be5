"""The GPU layer on lavapipe: device choice, object ownership, limits, upload/readback, pipelines."""

from __future__ import annotations

import ast

import pytest
from support import ROOT

from vkclouds.errors import VulkanError


def test_failed_vulkan_call_names_the_call_and_the_object():
    from vkclouds.gpu._vk import call, vk

    def vkCreateBuffer(*_):
        raise vk.VkErrorOutOfDeviceMemory()

    with pytest.raises(VulkanError, match=r"vkCreateBuffer failed with VK_ERROR_OUT_OF_DEVICE_MEMORY while creating the staging buffer \(4 MiB\)"):
        call(vkCreateBuffer, None, what="creating the staging buffer (4 MiB)")


def test_vulkan_is_imported_only_in_the_gpu_layer():
    offenders = []
    for py in (ROOT / "vkclouds").rglob("*.py"):
        rel = py.relative_to(ROOT / "vkclouds")
        if rel.parts[0] == "gpu":
            continue
        tree = ast.parse(py.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
                names += [f"{node.module}.{a.name}" for a in node.names]
            if any(n == "vulkan" or n.startswith("vulkan.") or n.startswith("vkclouds.gpu._vk") for n in names):
                offenders.append(str(rel))
    assert not offenders, offenders
