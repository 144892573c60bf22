"""Operation plugins: the calibration procedures of Stages I, II and III.

Each stage is a manifest package (``stage1``, ``stage2``, ``stage3``) whose factory is in
:mod:`.base`; the procedure code (``staralign.core.procedures``) is imported only when the
operation runs, so a missing or broken procedure module fails that operation alone, with its
traceback, and never discovery.
"""
