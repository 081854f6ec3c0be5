"""The package's version, in a module of its own: every layer may import it (vkclouds/__init__.py
re-exports it; the package root imports the Python API, which no lower layer may import)."""

__version__ = "0.1.0"
