"""Choosing a physical device, in the manner of vk-bootstrap's PhysicalDeviceSelector: what a
caller needs (``Requirements``: features of the Vulkan 1.0, 1.1 and 1.2 structs, device
extensions, volume formats; some only where offered), what each device offers (``DeviceFacts``,
gathered once from Vulkan by ``gather``), why each falls short (``survey``: a report with
reasons, per caller and per command a client names), and the one rule that picks a device
(``choose``), used by ``Context`` and by `vkclouds devices` alike.

Everything but ``gather`` is plain data and rules: tests/unit/test_selection.py runs them on fake
devices, no driver needed. This module knows no command names: a client passes its own
(vkclouds/cli.py's COMMANDS).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from vkclouds.errors import DeviceUnsuitable, NoVulkanDriver
from vkclouds.gpu._vk import INSTALL_HINT, ffi, vk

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
TYPE_RANK = {"DISCRETE_GPU": 4, "INTEGRATED_GPU": 3, "VIRTUAL_GPU": 2, "OTHER": 1, "CPU": 0}
# The bindings leave the Vulkan 1.1 names of these two bits as None; values from the spec.
FORMAT_FEATURE_TRANSFER_SRC = 0x4000
FORMAT_FEATURE_TRANSFER_DST = 0x8000


@dataclass(frozen=True)
class Requirements:
    """What a caller needs of a device (on top of Vulkan 1.2 and a graphics+compute queue):
    ``features`` (members of VkPhysicalDeviceFeatures, ...Vulkan11Features or ...Vulkan12Features)
    and ``extensions`` it cannot run without, volume formats it must write from a compute shader
    and sample; ``optional_features`` and ``optional_extensions`` are enabled where offered."""

    name: str
    features: tuple[str, ...] = ()
    volume_formats: tuple[str, ...] = ()
    extensions: tuple[str, ...] = ()
    optional_features: tuple[str, ...] = ()
    optional_extensions: tuple[str, ...] = ()
    api_version: tuple[int, int, int] = API_VERSION  # the Vulkan version the device must have

    def __or__(self, other: Requirements) -> Requirements:
        def both(a, b):
            return tuple(dict.fromkeys(a + b))

        return Requirements(
            f"{self.name}+{other.name}",
            both(self.features, other.features),
            both(self.volume_formats, other.volume_formats),
            both(self.extensions, other.extensions),
            both(self.optional_features, other.optional_features),
            both(self.optional_extensions, other.optional_extensions),
            max(self.api_version, other.api_version),
        )


# enabled wherever the device has them (a caller's required ones come on top)
OPTIONAL_FEATURES = (
    "tessellationShader",
    "geometryShader",
    "shaderStorageImageWriteWithoutFormat",
    "fillModeNonSolid",
    "pipelineStatisticsQuery",
    "sampleRateShading",
    "samplerAnisotropy",
    "multiDrawIndirect",
    "drawIndirectCount",
    "independentBlend",  # the deferred path's geometry pass writes the colour or the surface buffer, not both (vkclouds/renderer/clouds.py)
)
ANY = Requirements("any", optional_features=OPTIONAL_FEATURES)  # check-shaders, devices: any Vulkan 1.2 device with graphics+compute


def noise_requirements(volume_format: str) -> Requirements:
    return Requirements(f"noise ({volume_format})", ("shaderStorageImageWriteWithoutFormat",), (volume_format,), optional_features=OPTIONAL_FEATURES)


# the renderer draws a tessellated plane over the default half-float volume
RENDER = noise_requirements("r16f") | Requirements("render", ("tessellationShader",))

# How the renderer issues the draws its culling pass writes (vkclouds/renderer/clouds.py), best first:
# vkCmdDrawIndexedIndirectCount (Vulkan 1.2's drawIndirectCount), one vkCmdDrawIndexedIndirect of
# every slot (multiDrawIndirect; unused slots draw nothing), or one such call a slot.
DRAW_PATHS = {"count": "indirect count", "multi": "multi-draw indirect, fixed slots", "single": "one indirect draw a slot"}


def draw_path_for(features) -> str:
    if "drawIndirectCount" in features:
        return "count"
    return "multi" if "multiDrawIndirect" in features else "single"


def version_str(v: int) -> str:
    return f"{v >> 22}.{(v >> 12) & 0x3FF}.{v & 0xFFF}"


@dataclass(frozen=True)
class DeviceFacts:
    """What one physical device offers, as plain data (a fake one in tests)."""

    index: int
    name: str
    type: str  # DISCRETE_GPU, INTEGRATED_GPU, VIRTUAL_GPU, CPU, OTHER
    driver: str
    api_version: int  # VK_MAKE_VERSION
    features: frozenset[str] = frozenset()  # every feature of the 1.0, 1.1 and 1.2 structs it has
    extensions: frozenset[str] = frozenset()
    volume_formats: frozenset[str] = frozenset()  # keys of VOLUME_FORMATS usable as storage + sampled 3D images
    queue_family: int | None = None  # the first graphics+compute family
    handle: object = None


@dataclass
class DeviceReport:
    """One physical device as `vkclouds devices` shows it: why it cannot meet the caller's
    requirements (empty: usable) and, per command a client named, what it lacks for that."""

    facts: DeviceFacts
    reasons: list[str] = field(default_factory=list)
    commands: dict[str, list[str]] = field(default_factory=dict)

    index = property(lambda self: self.facts.index)
    name = property(lambda self: self.facts.name)
    type = property(lambda self: self.facts.type)
    driver = property(lambda self: self.facts.driver)
    handle = property(lambda self: self.facts.handle)
    queue_family = property(lambda self: self.facts.queue_family)

    @property
    def api_version(self) -> str:
        return version_str(self.facts.api_version)

    @property
    def draw_path(self) -> str:
        return draw_path_for(self.facts.features)

    @property
    def usable(self) -> bool:
        return not self.reasons

    @property
    def rank(self) -> int:
        return TYPE_RANK.get(self.type, 1)

    def line(self) -> str:
        status = "usable" if self.usable else "not usable: " + "; ".join(self.reasons)
        return f"[{self.index}] {self.name} ({self.type.lower().replace('_', ' ')}, driver {self.driver}, Vulkan {self.api_version}): {status}"

    def commands_line(self) -> str:
        runs = [c for c, lack in self.commands.items() if not lack]
        cannot = [f"{c} ({'; '.join(lack)})" for c, lack in self.commands.items() if lack]
        text = "runs " + (", ".join(runs) if runs else "nothing")
        return text + (f"; cannot run {', '.join(cannot)}" if cannot else "") + f"; draws: {DRAW_PATHS[self.draw_path]}"


def lacks(facts: DeviceFacts, req: Requirements) -> list[str]:
    """Why ``facts`` cannot meet ``req`` (empty: it can), in the order a user fixes them."""
    out = []
    if facts.api_version < vk_make_version(*req.api_version):
        out.append(f"Vulkan {version_str(facts.api_version)} < {req.api_version[0]}.{req.api_version[1]}")
    if facts.queue_family is None:
        out.append("no graphics+compute queue")
    out += [f"no {f}" for f in req.features if f not in facts.features]
    out += [f"no {e}" for e in req.extensions if e not in facts.extensions]
    out += [f"{v} not usable as a storage+sampled image" for v in req.volume_formats if v not in facts.volume_formats]
    return out


def vk_make_version(major: int, minor: int, patch: int) -> int:
    return (major << 22) | (minor << 12) | patch


def survey(devices: list[DeviceFacts], req: Requirements, commands: dict[str, Requirements] | None = None) -> list[DeviceReport]:
    """A report of every device against ``req`` and, per command of ``commands``, against its own."""
    return [DeviceReport(f, lacks(f, req), {c: lacks(f, r) for c, r in (commands or {}).items()}) for f in devices]


def choose(reports: list[DeviceReport], req_name: str, wanted: str | None = None) -> DeviceReport:
    """The one rule: among the devices whose name contains ``wanted`` (case-insensitive; all
    when None), the usable one of the best type (a discrete GPU over an integrated, virtual or
    other one, lavapipe's CPU device last), the first of equals. DeviceUnsuitable says why none."""
    if not reports:
        raise NoVulkanDriver(f"Vulkan found no physical device; {INSTALL_HINT}")
    pool = reports
    if wanted:
        pool = [r for r in reports if wanted.lower() in r.name.lower()]
        if not pool:
            raise DeviceUnsuitable(f"no Vulkan device matches --gpu {wanted!r} (devices: {', '.join(r.name for r in reports)})")
    usable = [r for r in pool if r.usable]
    if not usable:
        raise DeviceUnsuitable(f"no Vulkan device can run {req_name}: " + " | ".join(r.line() for r in pool))
    return max(usable, key=lambda r: (r.rank, -r.index))


def enabled_features(facts: DeviceFacts, req: Requirements) -> frozenset[str]:
    """The features a device made for ``req`` enables: the required ones and the optional ones offered."""
    return frozenset(req.features) | frozenset(f for f in req.optional_features if f in facts.features)


# ---------------------------------------------------------------- the Vulkan side
def struct_fields(struct: str) -> list[str]:
    return [n for n, _ in ffi.typeof(struct).fields if n not in ("sType", "pNext")]


def _features(pd) -> frozenset[str]:
    f10 = vk.vkGetPhysicalDeviceFeatures(pd)
    names = {f for f in struct_fields("VkPhysicalDeviceFeatures") if getattr(f10, f)}
    try:
        f11, f12 = vk.VkPhysicalDeviceVulkan11Features(), vk.VkPhysicalDeviceVulkan12Features()
        f11.pNext = ffi.addressof(f12)
        vk.vkGetPhysicalDeviceFeatures2(pd, vk.VkPhysicalDeviceFeatures2(pNext=f11))
        names |= {f for f in struct_fields("VkPhysicalDeviceVulkan11Features") if getattr(f11, f)}
        names |= {f for f in struct_fields("VkPhysicalDeviceVulkan12Features") if getattr(f12, f)}
    except Exception:  # a 1.0 driver without the query: the core features alone
        pass
    return frozenset(names)


def _volume_formats(pd) -> frozenset[str]:
    need = vk.VK_FORMAT_FEATURE_STORAGE_IMAGE_BIT | vk.VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT | FORMAT_FEATURE_TRANSFER_SRC | FORMAT_FEATURE_TRANSFER_DST
    out = set()
    for short, name in VOLUME_FORMATS.items():
        have = vk.vkGetPhysicalDeviceFormatProperties(pd, getattr(vk, name)).optimalTilingFeatures
        if have & need == need:
            out.add(short)
    return frozenset(out)


def _device_type(t: int) -> str:
    for name in TYPE_RANK:
        if t == getattr(vk, f"VK_PHYSICAL_DEVICE_TYPE_{name}", -1):
            return name
    return "OTHER"


def gather(instance, enumerate_fn) -> list[DeviceFacts]:
    """Every physical device's facts (``enumerate_fn``: the caller's vkEnumerate* wrapper, which
    turns a broken driver manifest into a one-line error)."""
    out = []
    for i, pd in enumerate(enumerate_fn(vk.vkEnumeratePhysicalDevices, instance)):
        props = vk.vkGetPhysicalDeviceProperties(pd)
        driver = "?"
        try:
            drv = vk.VkPhysicalDeviceDriverProperties()
            vk.vkGetPhysicalDeviceProperties2(pd, vk.VkPhysicalDeviceProperties2(pNext=drv))
            driver = f"{ffi.string(drv.driverName).decode()} {ffi.string(drv.driverInfo).decode()}".strip()
        except Exception:  # very old drivers: keep the '?'
            pass
        want = vk.VK_QUEUE_GRAPHICS_BIT | vk.VK_QUEUE_COMPUTE_BIT
        family = next(
            (qi for qi, fam in enumerate(vk.vkGetPhysicalDeviceQueueFamilyProperties(pd)) if fam.queueFlags & want == want and fam.queueCount > 0),
            None,
        )
        exts = frozenset(e.extensionName for e in enumerate_fn(vk.vkEnumerateDeviceExtensionProperties, pd, None))
        out.append(
            DeviceFacts(
                i, props.deviceName, _device_type(props.deviceType), driver, props.apiVersion, _features(pd), exts, _volume_formats(pd), family, pd
            )
        )
    return out
