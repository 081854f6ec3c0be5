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
from dataclasses import replace

from vkclouds.errors import ConfigError, NoVulkanDriver, ValidationFailure, VulkanError
from vkclouds.gpu._vk import INSTALL_HINT, call, ffi, require_vulkan, track, untrack, vk, vk_error_name
from vkclouds.gpu.selection import (
    ANY,
    API_VERSION,
    RENDER,
    DeviceReport,
    Requirements,
    choose,
    enabled_features,
    gather,
    struct_fields,
    survey,
)

log = logging.getLogger("vkclouds.gpu")

VALIDATION_LAYER = "VK_LAYER_KHRONOS_validation"
__all__ = ["Context", "list_devices", "DeviceReport", "validation_requested"]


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
    "VK_KHR_fragment_shader_barycentric": ((), "VkPhysicalDeviceFragmentShaderBarycentricFeaturesKHR", ("fragmentShaderBarycentric",)),
    "VK_KHR_fragment_shading_rate": (
        (),
        "VkPhysicalDeviceFragmentShadingRateFeaturesKHR",
        ("pipelineFragmentShadingRate", "primitiveFragmentShadingRate", "attachmentFragmentShadingRate"),
    ),
    "VK_KHR_shader_clock": ((), "VkPhysicalDeviceShaderClockFeaturesKHR", ("shaderSubgroupClock", "shaderDeviceClock")),
    "VK_EXT_fragment_shader_interlock": (
        (),
        "VkPhysicalDeviceFragmentShaderInterlockFeaturesEXT",
        ("fragmentShaderSampleInterlock", "fragmentShaderPixelInterlock", "fragmentShaderShadingRateInterlock"),
    ),
}
# shader extensions without features of their own: enabled wherever the device offers them
FEATURELESS_EXTENSIONS = ("VK_KHR_shader_non_semantic_info",)


def _chain(structs: list) -> None:
    for a, b in zip(structs, structs[1:], strict=False):
        a.pNext = ffi.addressof(b)
    structs[-1].pNext = ffi.NULL


def _every_feature(pd, offered: frozenset[str], api_version=API_VERSION):
    """The Vulkan 1.1/1.2 feature structs with every feature the device has, followed by one
    struct for each of SHADER_EXTENSIONS that the device offers, has the features for and whose
    dependencies are met. Returns (pNext chain or None, structs to keep alive, extensions to
    enable, feature names enabled)."""

    def offered_with_deps(ext: str) -> bool:
        return ext in offered and all(offered_with_deps(d) for d in SHADER_EXTENSIONS.get(ext, ((),))[0])

    exts = [e for e in SHADER_EXTENSIONS if offered_with_deps(e)]
    f11, f12 = vk.VkPhysicalDeviceVulkan11Features(), vk.VkPhysicalDeviceVulkan12Features()
    core = [f11, f12] + ([vk.VkPhysicalDeviceVulkan13Features()] if tuple(api_version) >= (1, 3, 0) else [])
    asked = {e: getattr(vk, SHADER_EXTENSIONS[e][1])() for e in exts}
    _chain([*core, *asked.values()])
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
    structs = [*core, *(getattr(vk, SHADER_EXTENSIONS[e][1])(**has[e]) for e in on)]
    _chain(structs)
    names = [f for f in struct_fields("VkPhysicalDeviceVulkan11Features") if getattr(f11, f)]
    names += [f for f in struct_fields("VkPhysicalDeviceVulkan12Features") if getattr(f12, f)] + [m for e in on for m in has[e]]
    if len(core) > 2:
        names += [f for f in struct_fields("VkPhysicalDeviceVulkan13Features") if getattr(core[2], f)]
    deps = [d for e in on for d in SHADER_EXTENSIONS[e][0] if d not in SHADER_EXTENSIONS]
    plain = [e for e in FEATURELESS_EXTENSIONS if e in offered]
    return f11, structs, [*dict.fromkeys(deps), *on, *plain], names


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
        performance_warnings: bool = True,
        api_version: tuple[int, int, int] | None = None,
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
        self.api_version = tuple(api_version or API_VERSION)  # the instance's and the device's (check-shaders: 1.3 for vulkan1.3 modules)
        self.performance_warnings = performance_warnings  # the layer's performance messages too (off: validation only)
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
            layer_exts = {p.extensionName for p in _enumerate(vk.vkEnumerateInstanceExtensionProperties, VALIDATION_LAYER)}
            if vk.VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME in layer_exts:
                exts.append(vk.VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME)
        from_layer = (vk.VK_EXT_DEBUG_UTILS_EXTENSION_NAME, vk.VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME)
        missing = [e for e in exts if e not in exts_avail and e not in from_layer]
        if missing:
            raise NoVulkanDriver(f"Vulkan instance extension(s) {', '.join(missing)} not available")
        app_info = vk.VkApplicationInfo(
            pApplicationName=app_name,
            applicationVersion=vk.VK_MAKE_VERSION(0, 1, 0),
            pEngineName="vkclouds",
            engineVersion=vk.VK_MAKE_VERSION(0, 1, 0),
            apiVersion=vk.VK_MAKE_VERSION(*self.api_version),
        )
        # Synchronization validation with the layer: a hazard between passes (a compute write a
        # later stage reads without a barrier) is a message like any other, so strict mode fails it.
        # The struct is bound to a name: it must outlive vkCreateInstance.
        features = None
        if vk.VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME in exts:
            features = vk.VkValidationFeaturesEXT(
                enabledValidationFeatureCount=1,
                pEnabledValidationFeatures=[vk.VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT],
            )
        info = vk.VkInstanceCreateInfo(
            pNext=features,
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
                | (vk.VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT if self.performance_warnings else 0),
                pfnUserCallback=_debug_callback,
            )
            messenger = call(create, inst, minfo, None, what="creating the validation messenger")
            self._own_handle("VkDebugUtilsMessengerEXT", lambda: destroy(inst, messenger, None))

    # ------------------------------------------------------------------ devices
    def _pick_device(self, wanted: str | None, device_exts) -> None:
        req = replace(self.requirements, extensions=tuple(dict.fromkeys(self.requirements.extensions + tuple(device_exts))))
        reports = survey(gather(self.instance, _enumerate), req)
        best = choose(reports, req.name, wanted)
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
        facts = self.report.facts
        on = enabled_features(facts, self.requirements)
        exts = list(device_exts)
        keep = None
        if self.every_feature:
            # check-shaders judges a shader by what the device can do, not by what the renderer uses
            chain, keep, shader_exts, names = _every_feature(self.physical_device, self.device_extensions(), self.api_version)
            features = vk.vkGetPhysicalDeviceFeatures(self.physical_device)
            exts += [e for e in shader_exts if e not in exts]
            self.shader_extensions = frozenset(shader_exts)
            enable = dict.fromkeys([*on, *(f for f in struct_fields("VkPhysicalDeviceFeatures") if getattr(features, f)), *names], True)
        else:
            exts += [e for e in self.requirements.optional_extensions if e in facts.extensions and e not in exts]
            enable = dict.fromkeys(on, True)
            core = set(struct_fields("VkPhysicalDeviceFeatures"))
            features = vk.VkPhysicalDeviceFeatures(**{f: True for f in on if f in core})
            f11 = {f: True for f in on if f in set(struct_fields("VkPhysicalDeviceVulkan11Features"))}
            f12 = {f: True for f in on if f in set(struct_fields("VkPhysicalDeviceVulkan12Features"))}
            structs = ([vk.VkPhysicalDeviceVulkan11Features(**f11)] if f11 else []) + ([vk.VkPhysicalDeviceVulkan12Features(**f12)] if f12 else [])
            if structs:
                _chain(structs)
            chain, keep = (structs[0] if structs else None), structs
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


def list_devices(requirements: Requirements = ANY, commands: dict[str, Requirements] | None = None) -> list[DeviceReport]:
    """Reports for `vkclouds devices` (per command of ``commands``, what a device lacks for it),
    with a throw-away instance (no validation)."""
    require_vulkan()
    app_info = vk.VkApplicationInfo(pApplicationName="vkclouds", apiVersion=vk.VK_MAKE_VERSION(*API_VERSION))
    info = vk.VkInstanceCreateInfo(pApplicationInfo=app_info)
    try:
        inst = vk.vkCreateInstance(info, None)
    except (vk.VkError, vk.VkException) as exc:
        raise instance_failure(exc) from exc
    track("VkInstance")
    try:
        reports = survey(gather(inst, _enumerate), requirements, commands)
    finally:
        vk.vkDestroyInstance(inst, None)
        untrack("VkInstance")
    if not reports:
        raise NoVulkanDriver(f"Vulkan found no physical device; {INSTALL_HINT}")
    return reports
