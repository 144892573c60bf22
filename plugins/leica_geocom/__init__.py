"""Leica GeoCOM theodolite plugin (``leica-geocom``).

This package's ``__init__`` stays import-free; its manifest entry is in
``staralign/plugins/plugin.json`` and the driver (:mod:`.driver`) is imported only when the
plugin is used.
"""
