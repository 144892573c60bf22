"""StarAlign: intercalibration of spacecraft attitude-instrument frames.

Sub-packages: :mod:`staralign.core` (Qt-free engine), :mod:`staralign.app` (shell and CLI),
:mod:`staralign.plugins` (built-in device and operation plugins).
"""

__version__ = "0.1.0"
