"""Manual theodolite plugin (``manual-theodolite``): the operator types the circle readings.

Import-free ``__init__``; the code is in :mod:`.driver`.
"""
