"""The engine's fences: no module of ``staralign.core`` imports Qt (or the GUI's plotting and 3D
libraries), and none imports the simulation (``staralign.sim``, the simulated instruments of
``staralign.plugins.sim_devices``): estimators never see the truth.

Checked twice: statically (every import statement of every ``core/**/*.py``, relative and
inside functions included) and dynamically (what ``sys.modules`` holds after importing every
core module in a fresh interpreter).
"""
from __future__ import annotations

import ast
import json
import pathlib
import subprocess
import sys

import pytest
import staralign.core

CORE_DIR = pathlib.Path(staralign.core.__file__).parent
#: top-level packages the engine must not load
GUI_TOPS = ("PySide6", "shiboken6", "pyqtgraph", "pyvista", "pyvistaqt", "vtk", "vtkmodules",
            "superqt")
#: the simulation: packages no estimator may import
SIM_PACKAGES = ("staralign.sim", "staralign.plugins.sim_devices")


def _is_under(name: str, packages) -> bool:
    return any(name == p or name.startswith(p + ".") for p in packages)


def _module_name(path: pathlib.Path, root: pathlib.Path, package: str) -> tuple[str, bool]:
    """Dotted name of ``path`` under ``root`` (the folder of ``package``) and whether it is a
    package's ``__init__``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts.pop()
    return ".".join([package, *parts]), is_pkg


def imported_names(path: pathlib.Path, root: pathlib.Path, package: str) -> list[tuple[int, str]]:
    """``(line, absolute module name)`` of every import in the file, wherever it is (module
    level, functions, ``try`` blocks), relative imports resolved; ``from X import y`` gives
    both ``X`` and ``X.y`` (``y`` may be a module); ``importlib.import_module("...")`` and
    ``__import__("...")`` with a literal name count too."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    name, is_pkg = _module_name(path, root, package)
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)] if node.level > 1 else list(here)
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names if a.name != "*"]
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
                   or (isinstance(node.func, ast.Name)
                       and node.func.id in ("import_module", "__import__")))):
            out.append((node.lineno, node.args[0].value))
    return out


def forbidden_imports(root: pathlib.Path, package: str) -> list[str]:
    """Every import of Qt / GUI libraries or of the simulation in the package at ``root``."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        for line, mod in imported_names(path, root, package):
            if mod.split(".")[0] in GUI_TOPS or _is_under(mod, SIM_PACKAGES):
                bad.append(f"{path.relative_to(root.parent)}:{line}: imports {mod}")
    return sorted(set(bad))


def test_no_core_module_imports_qt_or_the_simulation_statically():
    files = list(CORE_DIR.rglob("*.py"))
    assert len(files) > 15  # the engine is there (the walk is not silently empty)
    assert forbidden_imports(CORE_DIR, "staralign.core") == []


def test_the_static_check_sees_every_kind_of_import(tmp_path):
    """The checker itself: each way of importing the simulation or Qt is caught, allowed
    imports are not."""
    pkg = tmp_path / "core"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "ok.py").write_text("import numpy\nfrom . import obsfile\nfrom ..app import cli\n"
                               "from staralign.simple import x\n")
    (pkg / "a.py").write_text("from .. import sim\n")
    (pkg / "b.py").write_text("def f():\n    from ..sim.virtual import VirtualStandSession\n")
    (pkg / "sub" / "c.py").write_text("try:\n    import staralign.sim.simulator as s\n"
                                      "except ImportError:\n    s = None\n")
    (pkg / "sub" / "d.py").write_text("from ...plugins.sim_devices import servers\n")
    (pkg / "e.py").write_text("import importlib\nm = importlib.import_module('staralign.sim')\n")
    (pkg / "f.py").write_text("class W:\n    def show(self):\n        from PySide6 import QtCore\n")
    (pkg / "g.py").write_text("import pyvista as pv\n")
    bad = forbidden_imports(pkg, "staralign.core")
    flagged = {b.split(":")[0] for b in bad}
    assert flagged == {f"core/{n}" for n in ("a.py", "b.py", "sub/c.py", "sub/d.py", "e.py",
                                            "f.py", "g.py")}, bad
    assert "core/b.py:2: imports staralign.sim.virtual" in bad
    assert "core/sub/d.py:1: imports staralign.plugins.sim_devices" in bad


_PROBE = """
import importlib, json, pkgutil, sys
import staralign.core as c
names = sorted(m.name for m in pkgutil.walk_packages(c.__path__, 'staralign.core.'))
for n in names:
    importlib.import_module(n)
print(json.dumps({"imported": names, "modules": sorted(sys.modules)}))
"""


@pytest.fixture(scope="module")
def fresh_core_import():
    """Import every core module in a fresh interpreter; its module list afterwards."""
    r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_importing_every_core_module_loads_no_qt(fresh_core_import):
    want = {f"staralign.core.{p.stem}" for p in CORE_DIR.glob("*.py") if p.stem != "__init__"}
    assert want <= set(fresh_core_import["imported"])
    bad = [m for m in fresh_core_import["modules"] if m.split(".")[0] in GUI_TOPS]
    assert not bad, bad


def test_importing_every_core_module_loads_no_simulation(fresh_core_import):
    bad = [m for m in fresh_core_import["modules"] if _is_under(m, SIM_PACKAGES)]
    assert not bad, bad
