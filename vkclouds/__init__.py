"""vkclouds: stylised, animated cloud backgrounds rendered with Vulkan (the "Lucky Bioms: Clouds" technique)."""

__version__ = "0.1.0"
