"""Example operation: a StarAlign operation plugin (keep this file import-free).

StarAlign reads the manifest ``plugin.json`` next to this file (the distribution's devices and
operations, its ``contributions``) without importing the package; the code (``operation.py``)
is imported only when the operation is first used.
"""
