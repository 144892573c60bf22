"""Leica GeoCOM theodolite plugin (``leica-geocom``).

This package's ``__init__`` stays import-free: discovery reads ``plugin.json`` beside it and
the driver (:mod:`.driver`) is imported only when the plugin is used.
"""
