"""Example operation: a StarAlign operation plugin (keep this file import-free).

StarAlign reads ``plugin.json`` next to this file without importing the package; the code
(``operation.py``) is imported only when the plugin is first used.
"""
