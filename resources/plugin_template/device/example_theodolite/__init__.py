"""Example theodolite: a StarAlign device plugin (keep this file import-free).

StarAlign reads ``plugin.json`` next to this file without importing the package; the driver
(``driver.py``) is imported only when the plugin is first used.
"""
