"""The editable-install finder StarAlign's build backend (staralign_build.py) installs instead of
setuptools' own: the same finder (same mapping of packages onto folders, same handling of
namespace packages) without `pathlib` and `importlib.util`, which setuptools' imports at every
start of Python in the environment (with `urllib.parse`, `ipaddress`, `fnmatch`,
`contextlib`...): more than the interpreter's own start-up, and half of `staralign --help`
(issue 17). Used when every mapped folder is named as its package's last part: a mapped package
is then found by `PathFinder` in the folder above it, as a plain package is. No setuptools
import here: tests/test_startup.py runs the finder it writes.
"""

from __future__ import annotations

import os

#: the editable finder module, formatted as setuptools formats its own (``name``, ``mapping``
#: of package -> folder, ``namespaces`` of namespace package -> folders)
LEAN_FINDER = '''\
import sys
from importlib.machinery import ModuleSpec, PathFinder
from os.path import dirname

MAPPING: dict[str, str] = {mapping!r}
NAMESPACES: dict[str, list[str]] = {namespaces!r}
PATH_PLACEHOLDER = {name!r} + ".__path_hook__"


class _EditableFinder:  # MetaPathFinder
    @classmethod
    def find_spec(cls, fullname, path=None, target=None):
        if fullname in MAPPING:  # its folder is named as its last part
            return PathFinder.find_spec(fullname, path=[dirname(MAPPING[fullname])])
        parent, _, _child = fullname.rpartition(".")
        if parent and parent in MAPPING:
            return PathFinder.find_spec(fullname, path=[MAPPING[parent]])
        return None


class _EditableNamespaceFinder:  # PathEntryFinder
    @classmethod
    def _path_hook(cls, path):
        if path == PATH_PLACEHOLDER:
            return cls
        raise ImportError

    @classmethod
    def _paths(cls, fullname):
        paths = NAMESPACES[fullname]
        if not paths and fullname in MAPPING:
            paths = [MAPPING[fullname]]
        # never empty (a namespace needs a path), and asked again for nested namespaces
        return [*paths, PATH_PLACEHOLDER]

    @classmethod
    def find_spec(cls, fullname, target=None):
        if fullname in NAMESPACES:
            spec = ModuleSpec(fullname, None, is_package=True)
            spec.submodule_search_locations = cls._paths(fullname)
            return spec
        return None

    @classmethod
    def find_module(cls, _fullname):
        return None


def install():
    if not any(finder == _EditableFinder for finder in sys.meta_path):
        sys.meta_path.append(_EditableFinder)
    if not NAMESPACES:
        return
    if not any(hook == _EditableNamespaceFinder._path_hook for hook in sys.path_hooks):
        sys.path_hooks.append(_EditableNamespaceFinder._path_hook)
    if PATH_PLACEHOLDER not in sys.path:
        sys.path.append(PATH_PLACEHOLDER)
'''


def lean_finder(name: str, mapping: dict[str, str], namespaces: dict[str, list[str]]) -> str:
    """The source of the light editable finder (:data:`LEAN_FINDER`) for ``mapping``."""
    return LEAN_FINDER.format(name=name, mapping=dict(sorted(mapping.items())),
                              namespaces=namespaces)


def usable(mapping: dict[str, str]) -> bool:
    """Whether :func:`lean_finder` can serve ``mapping``: every folder named as its package's
    last part."""
    return all(os.path.basename(os.path.normpath(path)) == pkg.rpartition(".")[2]
               for pkg, path in mapping.items())
