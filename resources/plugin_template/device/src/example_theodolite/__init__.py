"""Example theodolite: a StarAlign device plugin (keep this file import-free).

StarAlign reads the manifest ``plugin.json`` next to this file (the distribution's devices and
operations, its ``contributions``) without importing the package; the driver (``driver.py``)
is imported only when the device is first used.
"""
