"""Built-in StarAlign devices and operations.

This package holds the staralign distribution's plugin manifest, ``plugin.json``: the list of
every device and operation it contributes, read by discovery without importing any code. It is
registered through the distribution's one entry point (``staralign = "staralign.plugins"`` in
the group ``staralign.plugins``), exactly as a vendor's package is; see ``docs/plugins.md``.
"""
