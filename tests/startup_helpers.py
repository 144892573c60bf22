"""The import hook of the start-up probes (``tests/gui/test_gui_startup.py``,
``tests/bench/bench_gui_startup.py``): Python source each puts in its fresh ``staralign gui``
child's script after defining ``recorded(name, do)`` (which calls ``do()`` to import and
notes what it wants) and importing ``builtins`` and ``importlib``. Every absolute import
through ``__import__`` or ``importlib.import_module`` then goes through ``recorded``."""

IMPORT_HOOK = r"""
real_import = builtins.__import__
def hook(name, globals=None, locals=None, fromlist=(), level=0):
    if level:
        return real_import(name, globals, locals, fromlist, level)
    return recorded(name, lambda: real_import(name, globals, locals, fromlist, level))
builtins.__import__ = hook
real_import_module = importlib.import_module
def import_module(name, package=None):
    if name.startswith("."):
        return real_import_module(name, package)
    return recorded(name, lambda: real_import_module(name, package))
importlib.import_module = import_module
"""
