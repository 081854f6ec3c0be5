"""Vulkan instance, validation messenger, physical-device choice with reasons, device, queue, pools.

A ``Context`` owns every Vulkan object made through it: resources register with it and are
destroyed in reverse order of creation by ``close()`` (idempotent), also on exceptions in a
``with`` block.
"""

from __future__ import annotations

import json
import logging
import os
import threading
from dataclasses import dataclass, field

from vkclouds.errors import ConfigError, DeviceUnsuitable, NoVulkanDriver, ValidationFailure, VulkanError
from vkclouds.gpu._vk import INSTALL_HINT, call, ffi, require_vulkan, track, untrack, vk, vk_error_name

log = logging.getLogger("vkclouds.gpu")

VALIDATION_LAYER = "VK_LAYER_KHRONOS_validation"
API_VERSION = (1, 2, 0)

# Formats the noise volume is stored in; the device must be able to write them from a compute
# shader (storage image) and filter them in the renderer (sampled, linear) as 3D images.
VOLUME_FORMATS = {
    "r8": "VK_FORMAT_R8_UNORM",
    "rgba8": "VK_FORMAT_R8G8B8A8_UNORM",
    "r16f": "VK_FORMAT_R16_SFLOAT",
    "rgba16f": "VK_FORMAT_R16G16B16A16_SFLOAT",
    "r32f": "VK_FORMAT_R32_SFLOAT",
    "rgba32f": "VK_FORMAT_R32G32B32A32_SFLOAT",
}


@dataclass(frozen=True)
class Requirements:
    """What a caller needs of a device: features to enable and volume formats it must be able to
    write from a compute shader and sample (on top of Vulkan 1.2 and a graphics+compute queue)."""

    name: str
    features: tuple[str, ...] = ()
    volume_formats: tuple[str, ...] = ()

    def __or__(self, other: Requirements) -> Requirements:
        return Requirements(
            f"{self.name}+{other.name}",
            tuple(dict.fromkeys(self.features + other.features)),
            tuple(dict.fromkeys(self.volume_formats + other.volume_formats)),
        )


ANY = Requirements("any")  # check-shaders, devices: any Vulkan 1.2 device with graphics+compute
NOISE_REQUIREMENTS = Requirements("noise", ("shaderStorageImageWriteWithoutFormat",))


def noise_requirements(volume_format: str) -> Requirements:
    return Requirements(f"noise ({volume_format})", NOISE_REQUIREMENTS.features, (volume_format,))


# the renderer draws a tessellated plane over the default half-float volume
RENDER = noise_requirements("r16f") | Requirements("render", ("tessellationShader",))
# `vkclouds devices` says which commands a device can run
COMMANDS = {
    "capture": RENDER,
    "view": RENDER,
    "bench render": RENDER,
    "noise": noise_requirements("r16f"),
    "bench noise": noise_requirements("r8"),
    "check-shaders": ANY,
}
# enabled wherever the device has them (the required ones are the caller's Requirements)
OPTIONAL_FEATURES = (
    "tessellationShader",
    "geometryShader",
    "shaderStorageImageWriteWithoutFormat",
    "fillModeNonSolid",
    "pipelineStatisticsQuery",
    "sampleRateShading",
    "samplerAnisotropy",
    "multiDrawIndirect",
)
# How the renderer issues the draws its culling pass writes (vkclouds/renderer/clouds.py), best first:
# vkCmdDrawIndexedIndirectCount (Vulkan 1.2's drawIndirectCount), one vkCmdDrawIndexedIndirect of
# every slot (multiDrawIndirect; unused slots draw nothing), or one such call a slot.
DRAW_PATHS = {"count": "indirect count", "multi": "multi-draw indirect, fixed slots", "single": "one indirect draw a slot"}


def draw_path_for(features) -> str:
    if "drawIndirectCount" in features:
        return "count"
    return "multi" if "multiDrawIndirect" in features else "single"


# Shader extensions a check-shaders context enables where the device offers them (with the
# extensions they depend on), and the one feature struct and members each needs: the mesh/task and
# ray-tracing pipelines of `vkclouds check-shaders` (vkclouds/gpu/check.py).
SHADER_EXTENSIONS = {
    "VK_EXT_mesh_shader": ((), "VkPhysicalDeviceMeshShaderFeaturesEXT", ("taskShader", "meshShader")),
    "VK_KHR_acceleration_structure": (
        ("VK_KHR_deferred_host_operations",),
        "VkPhysicalDeviceAccelerationStructureFeaturesKHR",
        ("accelerationStructure",),
    ),
    "VK_KHR_ray_tracing_pipeline": (
        ("VK_KHR_acceleration_structure",),
        "VkPhysicalDeviceRayTracingPipelineFeaturesKHR",
        ("rayTracingPipeline", "rayTraversalPrimitiveCulling"),
    ),
    "VK_KHR_ray_query": (("VK_KHR_acceleration_structure",), "VkPhysicalDeviceRayQueryFeaturesKHR", ("rayQuery",)),
}


def _fields(struct: str) -> list[str]:
    return [n for n, _ in ffi.typeof(struct).fields if n not in ("sType", "pNext")]


def _chain(structs: list) -> None:
    for a, b in zip(structs, structs[1:], strict=False):
        a.pNext = ffi.addressof(b)
    structs[-1].pNext = ffi.NULL


def _every_feature(pd, offered: frozenset[str]):
    """The Vulkan 1.1/1.2 feature structs with every feature the device has, followed by one
    struct for each of SHADER_EXTENSIONS that the device offers, has the features for and whose
    dependencies are met. Returns (pNext chain or None, structs to keep alive, extensions to
    enable, feature names enabled)."""

    def offered_with_deps(ext: str) -> bool:
        return ext in offered and all(offered_with_deps(d) for d in SHADER_EXTENSIONS.get(ext, ((),))[0])

    exts = [e for e in SHADER_EXTENSIONS if offered_with_deps(e)]
    f11, f12 = vk.VkPhysicalDeviceVulkan11Features(), vk.VkPhysicalDeviceVulkan12Features()
    asked = {e: getattr(vk, SHADER_EXTENSIONS[e][1])() for e in exts}
    _chain([f11, f12, *asked.values()])
    try:
        vk.vkGetPhysicalDeviceFeatures2(pd, vk.VkPhysicalDeviceFeatures2(pNext=f11))
    except Exception:  # a driver without the query: the core features alone
        return None, [], [], []
    has = {e: {m: True for m in SHADER_EXTENSIONS[e][2] if getattr(asked[e], m)} for e in exts}
    on: list[str] = []
    for e in exts:  # dependencies come first in SHADER_EXTENSIONS
        if has[e] and all(d in on for d in SHADER_EXTENSIONS[e][0] if d in SHADER_EXTENSIONS):
            on.append(e)
    # an extension's struct carries only the members named (others need further extensions)
    structs = [f11, f12, *(getattr(vk, SHADER_EXTENSIONS[e][1])(**has[e]) for e in on)]
    _chain(structs)
    names = [f for f in _fields("VkPhysicalDeviceVulkan11Features") if getattr(f11, f)]
    names += [f for f in _fields("VkPhysicalDeviceVulkan12Features") if getattr(f12, f)] + [m for e in on for m in has[e]]
    deps = [d for e in on for d in SHADER_EXTENSIONS[e][0] if d not in SHADER_EXTENSIONS]
    return f11, structs, [*dict.fromkeys(deps), *on], names


def _indirect_count_supported(pd) -> bool:
    """Vulkan 1.2's drawIndirectCount (VkPhysicalDeviceVulkan12Features)."""
    try:
        f12 = vk.VkPhysicalDeviceVulkan12Features()
        f2 = vk.VkPhysicalDeviceFeatures2(pNext=f12)
        vk.vkGetPhysicalDeviceFeatures2(pd, f2)
        return bool(f12.drawIndirectCount)
    except Exception:  # a 1.0 driver without the query: take the fallback
        return False


# The bindings leave the Vulkan 1.1 names of these two bits as None; values from the spec.
FORMAT_FEATURE_TRANSFER_SRC = 0x4000
FORMAT_FEATURE_TRANSFER_DST = 0x8000
_TYPE_RANK = {"DISCRETE_GPU": 4, "INTEGRATED_GPU": 3, "VIRTUAL_GPU": 2, "OTHER": 1, "CPU": 0}


VALIDATION_ON = ("1", "true", "yes", "on", "strict")
VALIDATION_OFF = ("", "0", "false", "no", "off")


def validation_requested(flag: bool | None = None) -> bool:
    """``--validation`` wins; otherwise VKCLOUDS_VALIDATION=1 turns the layer on (and a value
    that is neither on nor off is a ConfigError, not silently off)."""
    if flag is not None:
        return flag
    value = os.environ.get("VKCLOUDS_VALIDATION", "").strip().lower()
    if value not in VALIDATION_ON + VALIDATION_OFF:
        raise ConfigError(
            f"VKCLOUDS_VALIDATION={value!r}: use 1 (or true, yes, on) to turn the validation layer on, 0 (false, no, off) or nothing for off"
        )
    return value in VALIDATION_ON


def version_str(v: int) -> str:
    return f"{v >> 22}.{(v >> 12) & 0x3FF}.{v & 0xFFF}"


@dataclass
class DeviceReport:
    """One physical device as `vkclouds devices` shows it."""

    index: int
    name: str
    type: str
    driver: str
    api_version: str
    reasons: list[str] = field(default_factory=list)  # why it cannot meet the caller's requirements
    handle: object = None
    queue_family: int | None = None
    commands: dict[str, list[str]] = field(default_factory=dict)  # command -> what it lacks for it ([] = can run)
    draw_path: str = "single"  # how the renderer draws on it (DRAW_PATHS)

    @property
    def usable(self) -> bool:
        return not self.reasons

    @property
    def rank(self) -> int:
        return _TYPE_RANK.get(self.type, 1)

    def line(self) -> str:
        status = "usable" if self.usable else "not usable: " + "; ".join(self.reasons)
        return f"[{self.index}] {self.name} ({self.type.lower().replace('_', ' ')}, driver {self.driver}, Vulkan {self.api_version}): {status}"

    def commands_line(self) -> str:
        runs = [c for c, lack in self.commands.items() if not lack]
        cannot = [f"{c} ({'; '.join(lack)})" for c, lack in self.commands.items() if lack]
        text = "runs " + (", ".join(runs) if runs else "nothing")
        return text + (f"; cannot run {', '.join(cannot)}" if cannot else "") + f"; draws: {DRAW_PATHS[self.draw_path]}"


# The vulkan package keeps one Python callback for all messengers; route messages to every
# context that has validation on.
_MESSENGER_SINKS: list = []
_SINK_LOCK = threading.Lock()


def _debug_callback(severity, types, callback_data, user_data):
    try:
        msg = ffi.string(callback_data.pMessage).decode("utf-8", "replace")
    except Exception:  # pragma: no cover - defensive, a callback must never raise into C
        msg = "<unreadable validation message>"
    with _SINK_LOCK:
        sinks = list(_MESSENGER_SINKS)
    for sink in sinks:
        sink(int(severity), msg)
    return 0  # VK_FALSE: never abort the call


class Context:
    """Instance + device + queue + command pool, the owner of everything made through it."""

    def __init__(
        self,
        *,
        validation: bool | None = None,
        gpu: str | None = None,
        instance_extensions: tuple[str, ...] = (),
        device_extensions: tuple[str, ...] = (),
        app_name: str = "vkclouds",
        requirements: Requirements = RENDER,
        every_feature: bool = False,
    ):
        self.vk = require_vulkan()
        self.validation = validation_requested(validation)
        self.validation_messages: list[tuple[str, str]] = []
        self.log_validation = True  # check-shaders reports them per file instead
        self._children: list = []  # resources, closed LIFO before our own handles
        self._own: list[tuple[str, object]] = []  # (kind, destroy thunk) LIFO
        self._closed = False
        # One queue, one command pool: whatever records or submits on this context from more than
        # one thread (vkclouds.api.Renderer) holds this lock for the whole frame.
        self.lock = threading.RLock()
        self.every_feature = every_feature
        self.shader_extensions: frozenset[str] = frozenset()
        self.instance = None
        self.device = None
        try:
            self._create_instance(instance_extensions, app_name)
            self.requirements = requirements
            self._pick_device(gpu if gpu is not None else os.environ.get("VKCLOUDS_GPU") or None, device_extensions)
            self._create_device(device_extensions)
        except BaseException:
            self.close(check=False)
            raise

    # ------------------------------------------------------------------ ownership
    def _own_handle(self, kind: str, destroy) -> None:
        track(kind)
        self._own.append((kind, destroy))

    def adopt(self, resource) -> None:
        """Register a resource (anything with ``close()``) to be closed with this context."""
        self._children.append(resource)

    def release(self, resource) -> None:
        try:
            self._children.remove(resource)
        except ValueError:
            pass

    def close(self, check: bool = True) -> None:
        """Destroy every child, then our own handles, in reverse order of creation. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self.device is not None:
            try:
                vk.vkDeviceWaitIdle(self.device)
            except (vk.VkError, vk.VkException) as exc:  # device lost: still free what we can
                log.warning("vkDeviceWaitIdle failed with %s during close", vk_error_name(exc))
        for child in reversed(list(self._children)):  # a snapshot: close() cannot loop forever
            child.close()
        self._children.clear()
        while self._own:
            kind, destroy = self._own.pop()
            destroy()
            untrack(kind)
        with _SINK_LOCK:
            if self._sink in _MESSENGER_SINKS:
                _MESSENGER_SINKS.remove(self._sink)
        if check:
            self.check_validation()

    def check_validation(self) -> None:
        """Raise ValidationFailure if the validation layer reported anything (strict mode)."""
        if self.validation_messages:
            first = self.validation_messages[0][1].replace("\n", " ")
            raise ValidationFailure(f"validation layer reported {len(self.validation_messages)} message(s); first: {first[:400]}")

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        # Do not mask the original error with a validation summary.
        self.close(check=exc_type is None)

    # ------------------------------------------------------------------ instance
    def _sink(self, severity: int, msg: str) -> None:
        level = "error" if severity & vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT else "warning"
        self.validation_messages.append((level, msg))
        if self.log_validation:
            log.error("validation %s: %s", level, msg)

    def _create_instance(self, extra_exts, app_name) -> None:
        layers_avail = {p.layerName for p in _enumerate(vk.vkEnumerateInstanceLayerProperties)}
        exts_avail = {p.extensionName for p in _enumerate(vk.vkEnumerateInstanceExtensionProperties, None)}
        layers, exts = [], list(extra_exts)
        if self.validation:
            if VALIDATION_LAYER not in layers_avail:
                raise NoVulkanDriver(f"validation was requested but {VALIDATION_LAYER} is not installed; apt-get install vulkan-validationlayers")
            layers.append(VALIDATION_LAYER)
            exts.append(vk.VK_EXT_DEBUG_UTILS_EXTENSION_NAME)
        missing = [e for e in exts if e not in exts_avail and e != vk.VK_EXT_DEBUG_UTILS_EXTENSION_NAME]
        if missing:
            raise NoVulkanDriver(f"Vulkan instance extension(s) {', '.join(missing)} not available")
        app_info = vk.VkApplicationInfo(
            pApplicationName=app_name,
            applicationVersion=vk.VK_MAKE_VERSION(0, 1, 0),
            pEngineName="vkclouds",
            engineVersion=vk.VK_MAKE_VERSION(0, 1, 0),
            apiVersion=vk.VK_MAKE_VERSION(*API_VERSION),
        )
        info = vk.VkInstanceCreateInfo(
            pApplicationInfo=app_info,
            enabledLayerCount=len(layers),
            ppEnabledLayerNames=layers or None,
            enabledExtensionCount=len(exts),
            ppEnabledExtensionNames=exts or None,
        )
        try:
            self.instance = vk.vkCreateInstance(info, None)
        except (vk.VkError, vk.VkException) as exc:
            raise instance_failure(exc) from exc
        inst = self.instance
        self._own_handle("VkInstance", lambda: vk.vkDestroyInstance(inst, None))
        self.instance_extensions = tuple(exts)
        if self.validation:
            with _SINK_LOCK:
                _MESSENGER_SINKS.append(self._sink)
            create = vk.vkGetInstanceProcAddr(inst, "vkCreateDebugUtilsMessengerEXT")
            destroy = vk.vkGetInstanceProcAddr(inst, "vkDestroyDebugUtilsMessengerEXT")
            minfo = vk.VkDebugUtilsMessengerCreateInfoEXT(
                messageSeverity=vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT,
                messageType=vk.VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT
                | vk.VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT
                | vk.VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT,
                pfnUserCallback=_debug_callback,
            )
            messenger = call(create, inst, minfo, None, what="creating the validation messenger")
            self._own_handle("VkDebugUtilsMessengerEXT", lambda: destroy(inst, messenger, None))

    # ------------------------------------------------------------------ devices
    def _pick_device(self, wanted: str | None, device_exts) -> None:
        reports = survey_devices(self.instance, self.requirements, device_exts)
        if not reports:
            raise NoVulkanDriver(f"Vulkan found no physical device; {INSTALL_HINT}")
        pool = reports
        if wanted:
            pool = [r for r in reports if wanted.lower() in r.name.lower()]
            if not pool:
                names = ", ".join(r.name for r in reports)
                raise DeviceUnsuitable(f"no Vulkan device matches --gpu {wanted!r} (devices: {names})")
        usable = [r for r in pool if r.usable]
        if not usable:
            raise DeviceUnsuitable(f"no Vulkan device can run {self.requirements.name}: " + " | ".join(r.line() for r in pool))
        # Prefer a real GPU; lavapipe (a CPU device) is the fallback. Stable for equal ranks.
        best = max(usable, key=lambda r: (r.rank, -r.index))
        for r in reports:
            log.debug("device %s%s", r.line(), "  <- chosen" if r is best else "")
        self.report = best
        self.physical_device = best.handle
        self.queue_family = best.queue_family
        self.properties = vk.vkGetPhysicalDeviceProperties(best.handle)
        self.limits = self.properties.limits
        self.memory_properties = vk.vkGetPhysicalDeviceMemoryProperties(best.handle)
        self.device_name = best.name
        self.is_cpu = best.type == "CPU"

    def _create_device(self, device_exts) -> None:
        feats_avail = vk.vkGetPhysicalDeviceFeatures(self.physical_device)
        enable = {f: True for f in self.requirements.features}
        for f in OPTIONAL_FEATURES:
            if getattr(feats_avail, f):
                enable[f] = True
        exts = list(device_exts)
        keep = None
        if self.every_feature:
            # check-shaders judges a shader by what the device can do, not by what the renderer uses
            chain, keep, shader_exts, names = _every_feature(self.physical_device, self.device_extensions())
            features = feats_avail
            exts += [e for e in shader_exts if e not in exts]
            self.shader_extensions = frozenset(shader_exts)
            enable.update(dict.fromkeys([f for f in _fields("VkPhysicalDeviceFeatures") if getattr(feats_avail, f)] + names, True))
        else:
            features = vk.VkPhysicalDeviceFeatures(**enable)
            # drawIndirectCount (a Vulkan 1.2 feature) wherever the device has it
            chain = vk.VkPhysicalDeviceVulkan12Features(drawIndirectCount=True) if _indirect_count_supported(self.physical_device) else None
            if chain is not None:
                enable["drawIndirectCount"] = True
        self.features = frozenset(enable)
        priorities = ffi.new("float[]", [1.0])
        qinfo = vk.VkDeviceQueueCreateInfo(queueFamilyIndex=self.queue_family, queueCount=1, pQueuePriorities=priorities)
        info = vk.VkDeviceCreateInfo(
            queueCreateInfoCount=1,
            pQueueCreateInfos=[qinfo],
            enabledExtensionCount=len(exts),
            ppEnabledExtensionNames=exts or None,
            pEnabledFeatures=features,
            pNext=chain,
        )
        self.device = call(vk.vkCreateDevice, self.physical_device, info, None, what=f"creating the logical device on {self.device_name}")
        del keep  # the feature structs the chain points at, alive until the device is made
        dev = self.device
        self._own_handle("VkDevice", lambda: vk.vkDestroyDevice(dev, None))
        self.queue = vk.vkGetDeviceQueue(dev, self.queue_family, 0)
        pinfo = vk.VkCommandPoolCreateInfo(flags=vk.VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT, queueFamilyIndex=self.queue_family)
        self.command_pool = call(vk.vkCreateCommandPool, dev, pinfo, None, what="creating the command pool")
        pool = self.command_pool
        self._own_handle("VkCommandPool", lambda: vk.vkDestroyCommandPool(dev, pool, None))
        log.info("using %s (%s, Vulkan %s)", self.device_name, self.report.driver, self.report.api_version)

    # ------------------------------------------------------------------ helpers
    def device_extensions(self) -> frozenset[str]:
        """Every extension the physical device offers (not only those enabled); asked once."""
        if getattr(self, "_device_extensions", None) is None:
            self._device_extensions = frozenset(
                e.extensionName for e in _enumerate(vk.vkEnumerateDeviceExtensionProperties, self.physical_device, None)
            )
        return self._device_extensions

    def wait_idle(self) -> None:
        call(vk.vkDeviceWaitIdle, self.device, what="waiting for the device to go idle")

    def memory_type(self, type_bits: int, flags: int, what: str) -> int:
        """Index of the first memory type allowed by ``type_bits`` that has all of ``flags``."""
        mp = self.memory_properties
        for i in range(mp.memoryTypeCount):
            if type_bits & (1 << i) and (mp.memoryTypes[i].propertyFlags & flags) == flags:
                return i
        raise VulkanError(f"no memory type with flags 0x{flags:x} for {what} on {self.device_name}")

    def heap_size(self, type_index: int) -> int:
        mp = self.memory_properties
        return mp.memoryHeaps[mp.memoryTypes[type_index].heapIndex].size


def _enumerate(fn, *args):
    try:
        return fn(*args)
    except (vk.VkError, vk.VkException) as exc:
        # the loader reads the driver manifests here already: a broken one (not JSON) makes it
        # answer VK_ERROR_OUT_OF_HOST_MEMORY, so name the manifest when one is at fault
        problem = icd_problem()
        if problem:
            raise NoVulkanDriver(f"no usable Vulkan driver: {problem} ({fn.__name__}: {vk_error_name(exc)}); {INSTALL_HINT}") from exc
        if isinstance(exc, vk.VkErrorIncompatibleDriver):
            raise NoVulkanDriver(f"no Vulkan driver found; {INSTALL_HINT}") from exc
        raise VulkanError(f"{fn.__name__} failed with {vk_error_name(exc)}") from exc


def _lacks(pd, props, feats, req: Requirements) -> list[str]:
    """What ``pd`` lacks for ``req`` (features, volume formats)."""
    out = [f"no {f}" for f in req.features if not getattr(feats, f)]
    need = vk.VK_FORMAT_FEATURE_STORAGE_IMAGE_BIT | vk.VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT | FORMAT_FEATURE_TRANSFER_SRC | FORMAT_FEATURE_TRANSFER_DST
    for short in req.volume_formats:
        have = vk.vkGetPhysicalDeviceFormatProperties(pd, getattr(vk, VOLUME_FORMATS[short])).optimalTilingFeatures
        if have & need != need:
            out.append(f"{short} not usable as a storage+sampled image")
    return out


def survey_devices(instance, requirements: Requirements = RENDER, device_exts=()) -> list[DeviceReport]:
    """Every physical device with the reasons it cannot meet ``requirements`` (empty = usable)
    and, per vkclouds command, what it lacks for that command."""
    devices = _enumerate(vk.vkEnumeratePhysicalDevices, instance)
    reports = []
    for i, pd in enumerate(devices):
        props = vk.vkGetPhysicalDeviceProperties(pd)
        dtype = _device_type(props.deviceType)
        driver = "?"
        try:
            drv = vk.VkPhysicalDeviceDriverProperties()
            p2 = vk.VkPhysicalDeviceProperties2(pNext=drv)
            vk.vkGetPhysicalDeviceProperties2(pd, p2)
            driver = f"{ffi.string(drv.driverName).decode()} {ffi.string(drv.driverInfo).decode()}".strip()
        except Exception:  # very old drivers: keep the '?'
            pass
        rep = DeviceReport(i, props.deviceName, dtype, driver, version_str(props.apiVersion), handle=pd)
        if props.apiVersion < vk.VK_MAKE_VERSION(*API_VERSION):
            rep.reasons.append(f"Vulkan {rep.api_version} < 1.2")
        feats = vk.vkGetPhysicalDeviceFeatures(pd)
        base = list(rep.reasons)
        families = vk.vkGetPhysicalDeviceQueueFamilyProperties(pd)
        want = vk.VK_QUEUE_GRAPHICS_BIT | vk.VK_QUEUE_COMPUTE_BIT
        for qi, fam in enumerate(families):
            if fam.queueFlags & want == want and fam.queueCount > 0:
                rep.queue_family = qi
                break
        else:
            base.append("no graphics+compute queue")
        rep.reasons = base + _lacks(pd, props, feats, requirements)
        rep.commands = {cmd: base + _lacks(pd, props, feats, req) for cmd, req in COMMANDS.items()}
        rep.draw_path = draw_path_for(
            ({"drawIndirectCount"} if _indirect_count_supported(pd) else set()) | ({"multiDrawIndirect"} if feats.multiDrawIndirect else set())
        )
        if device_exts:
            avail = {e.extensionName for e in _enumerate(vk.vkEnumerateDeviceExtensionProperties, pd, None)}
            for e in device_exts:
                if e not in avail:
                    rep.reasons.append(f"no {e}")
        reports.append(rep)
    return reports


def _device_type(t: int) -> str:
    for name in ("DISCRETE_GPU", "INTEGRATED_GPU", "VIRTUAL_GPU", "CPU"):
        if t == getattr(vk, f"VK_PHYSICAL_DEVICE_TYPE_{name}"):
            return name
    return "OTHER"


ICD_DIRS = ("/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d", "/usr/share/vulkan/icd.d")


def icd_problem() -> str | None:
    """What is wrong with the Vulkan driver manifests (ICD JSON files) the loader reads, if
    anything: unreadable, not JSON, no library_path, a library that does not exist."""
    env = os.environ.get("VK_DRIVER_FILES") or os.environ.get("VK_ICD_FILENAMES")
    if env:
        where = "VK_DRIVER_FILES" if os.environ.get("VK_DRIVER_FILES") else "VK_ICD_FILENAMES"
        files = [f for f in env.split(os.pathsep) if f]
    else:
        where = "the system's icd.d folders"
        files = sorted(os.path.join(d, f) for d in ICD_DIRS if os.path.isdir(d) for f in os.listdir(d) if f.endswith(".json"))
        if not files:
            return f"no Vulkan driver manifest in {', '.join(ICD_DIRS)}"
    problems = []
    for f in files:
        try:
            with open(f, "rb") as fh:
                data = json.loads(fh.read(1 << 20))
        except OSError as exc:
            problems.append(f"{f} cannot be read ({exc.strerror or exc})")
            continue
        except ValueError:
            problems.append(f"{f} is not valid JSON")
            continue
        lib = data.get("ICD", {}).get("library_path") if isinstance(data, dict) and isinstance(data.get("ICD"), dict) else None
        if not isinstance(lib, str):
            problems.append(f"{f} has no ICD.library_path")
        elif os.sep in lib and not os.path.exists(lib if os.path.isabs(lib) else os.path.join(os.path.dirname(f), lib)):
            problems.append(f"{f} names a driver library {lib} that does not exist")
    if problems and len(problems) == len(files):
        return f"the Vulkan driver manifest {problems[0]} (from {where})"
    return None


def instance_failure(exc) -> Exception:
    """The one-line error for a failed vkCreateInstance: a driver (ICD) problem is named as one."""
    code = vk_error_name(exc)
    problem = icd_problem()
    if problem:
        return NoVulkanDriver(f"no usable Vulkan driver: {problem} (vkCreateInstance: {code}); {INSTALL_HINT}")
    if isinstance(exc, vk.VkErrorIncompatibleDriver):
        return NoVulkanDriver(f"no Vulkan driver found (vkCreateInstance: {code}); {INSTALL_HINT}")
    return VulkanError(f"vkCreateInstance failed with {code} while creating the Vulkan 1.2 instance")


def list_devices(requirements: Requirements = ANY) -> list[DeviceReport]:
    """Reports for `vkclouds devices`, with a throw-away instance (no validation)."""
    require_vulkan()
    app_info = vk.VkApplicationInfo(pApplicationName="vkclouds", apiVersion=vk.VK_MAKE_VERSION(*API_VERSION))
    info = vk.VkInstanceCreateInfo(pApplicationInfo=app_info)
    try:
        inst = vk.vkCreateInstance(info, None)
    except (vk.VkError, vk.VkException) as exc:
        raise instance_failure(exc) from exc
    track("VkInstance")
    try:
        reports = survey_devices(inst, requirements)
    finally:
        vk.vkDestroyInstance(inst, None)
        untrack("VkInstance")
    if not reports:
        raise NoVulkanDriver(f"Vulkan found no physical device; {INSTALL_HINT}")
    return reports
