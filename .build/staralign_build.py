"""The PEP 517 build backend of StarAlign: setuptools, with its editable-install finder made
light and one notice of its editable mode quieted.

`staralign` is a namespace package whose sub-packages are the repository's top-level folders
(`core/` is `staralign.core`, ...), mapped in pyproject.toml. For such a mapping setuptools'
editable install always uses its import finder, a module in site-packages that a `.pth` file
imports at every interpreter start, and that finder always emits an informational notice
(`setuptools.warnings.InformationOnly`, "Editable installation ... be careful with folders in
your working directory with the same name as your package"). The notice warns of a folder named
`staralign` shadowing the install; this tree has none (tests/test_build.py checks that, and that
an editable install prints no warning). Every other warning of setuptools passes, and wheels and
sdists are built by setuptools unchanged.

The finder setuptools writes imports `pathlib` and `importlib.util` at every start of Python in
the environment; the one installed instead (staralign_finder.py) does the same with
`importlib.machinery` alone (issue 17: start-up).
"""

from __future__ import annotations

import warnings

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403 (the whole PEP 517/660 interface)
from setuptools.warnings import InformationOnly
from staralign_finder import lean_finder, usable


def _finder_template(setuptools_template):
    def template(name, mapping, namespaces):
        if usable(mapping):
            return lean_finder(name, dict(mapping), namespaces)
        return setuptools_template(name, mapping, namespaces)
    return template


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    from setuptools.command import editable_wheel

    own = getattr(editable_wheel, "_finder_template", None)  # setuptools' private hook
    if own is not None:
        editable_wheel._finder_template = _finder_template(own)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Editable installation",
                                    category=InformationOnly)
            return _setuptools.build_editable(wheel_directory, config_settings,
                                              metadata_directory)
    finally:
        if own is not None:
            editable_wheel._finder_template = own
