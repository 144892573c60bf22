"""Start-up (issue 17 item 4): each command imports only its own module; the lazily built
parsers are the same as the whole parser's; the exact modules `solve` and `--help` import (none
they do not use); the light editable finder the build backend installs maps as setuptools'
does without its imports, and this environment starts with it."""
import argparse
import ast
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest
from staralign.app import cli

ROOT = Path(__file__).resolve().parents[1]


def _sub_help(parser, name):
    sub = next(a for a in parser._actions if a.dest == "command")
    return sub.choices[name].format_help()


def test_every_command_alone_has_the_same_parser_as_in_the_whole_parser():
    full = cli.build_parser()
    names = list(next(a for a in full._actions if a.dest == "command").choices)
    assert {"solve", "resume", "reject", "store", "gui"} <= set(names)
    for name in names:
        alone = cli.build_parser([name, "--help"])
        assert _sub_help(alone, name) == _sub_help(full, name), name


def test_unknown_command_gets_the_whole_parser_and_its_error(capsys):
    try:
        cli.main(["no-such-command"])
    except SystemExit as exc:
        assert exc.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'no-such-command'" in err and "'solve'" in err


def test_solve_imports_neither_other_commands_nor_the_store(tmp_path):
    f = tmp_path / "s.json"
    assert cli.main(["simulate", "stage1", "--points", "8", "--seed", "2", "--out",
                     str(f)]) == 0
    code = ("import sys; from staralign.app import cli; rc = cli.main(['solve', sys.argv[1]]); "
            "mods = sorted(m for m in sys.modules if m.startswith('staralign.app.commands.')); "
            "print(rc, 'staralign.core.store' in sys.modules, mods)")
    out = subprocess.run([sys.executable, "-c", code, str(f)], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "0 False ['staralign.app.commands.solve']", out


def test_the_help_table_lists_every_registered_command_with_its_help_and_module():
    full = cli.build_parser()
    sub = next(a for a in full._actions if a.dest == "command")
    registered = [(a.dest, a.help) for a in sub._choices_actions]
    assert registered == [(name, text) for name, _m, text in cli.COMMAND_HELP]
    for name, module, _text in cli.COMMAND_HELP:
        alone = cli.build_parser([name])
        assert name in next(a for a in alone._actions if a.dest == "command").choices
        assert cli._modules_for(name) == [module]
    light = cli.build_parser(["--help"])
    assert light.format_help() == full.format_help()


def test_help_imports_no_command_module_and_no_numpy():
    code = ("import sys; from staralign.app import cli\n"
            "try:\n    cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('staralign.app.commands.')"
            " or m == 'numpy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "[]", out


def test_solve_imports_no_scipy(tmp_path):
    f = tmp_path / "s.json"
    assert cli.main(["simulate", "stage1", "--points", "26", "--seed", "3", "--out",
                     str(f)]) == 0
    code = ("import sys; from staralign.app import cli; rc = cli.main(['solve', sys.argv[1]]); "
            "print(rc, sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))")
    out = subprocess.run([sys.executable, "-c", code, str(f)], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "0 []", out



def test_loading_a_stand_profile_imports_no_numpy(tmp_path):
    """``staralign gui --stand FILE`` checks the profile before its window's first paint:
    the check, its camera entries' too, needs no numpy (a bad camera entry is still
    refused)."""
    prof = tmp_path / "stand.json"
    assert cli.main(["stand", "new", str(prof)]) == 0
    bad = tmp_path / "bad.json"
    bad.write_text(prof.read_text(encoding="utf-8").replace('"focal_length_mm": ',
                                                            '"focal_length_mm": -'), "utf-8")
    code = ("import sys; from staralign.core import stand; p = stand.load(sys.argv[1]); "
            "cams = [i.camera for i in p.instruments if i.camera]\n"
            "try:\n    stand.load(sys.argv[2])\nexcept stand.StandFormatError as e:\n"
            "    why = 'focal_length_mm' in str(e)\n"
            "print(len(cams), why, 'numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code, str(prof), str(bad)],
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out.splitlines()[-1] == "1 True False", out


def test_loading_the_operation_plugins_imports_no_scipy():
    """The GUI loads every operation plugin before "Start scan" is usable: their core modules
    (frames, stage2, flight) import scipy where it is used, not when they are loaded (0.7 s of
    imports). A lookup on the graph then loads it."""
    code = ("import sys\nfrom staralign.core.pluginapi import PluginRegistry\n"
            "reg = PluginRegistry(); reg.discover()\n"
            "ops = [reg.load(r.id) for r in reg.of_kind('operation')]\n"
            "assert not reg.failures(), reg.failures()\n"
            "print(len(ops), sorted({m.split('.')[0] for m in sys.modules} & {'scipy'}))\n"
            "from staralign.core.frames import FrameGraph\n"
            "g = FrameGraph(); g.add_transition('a', 'b', [[0, -1, 0], [1, 0, 0], [0, 0, 1]],"
            " sigma_arcsec=1)\n"
            "g.add_transition('b', 'c', [[1, 0, 0], [0, 1, 0], [0, 0, 1]], sigma_arcsec=1)\n"
            "g.add_transition('a', 'c', [[0, -1, 0], [1, 0, 0], [0, 0, 1]], sigma_arcsec=1)\n"
            "g.transition('a', 'c')\n"
            "print('scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()
    n_ops, scipy_at_load = out[-2].split(" ", 1)
    assert int(n_ops) >= 5 and scipy_at_load == "[]", out
    assert out[-1] == "True"        # the loop's fusion did load it


# ------------------------------------------------------------------- what each start imports

#: every module of ours `staralign solve FILE` imports for one session (README "Start-up"): one
#: more is a regression of its start-up (or belongs here, with a reason)
SOLVE_MODULES = sorted(
    ["staralign", "staralign.app", "staralign.app.cli", "staralign.app.commands",
     "staralign.app.commands.solve"]
    + [f"staralign.core{m}" for m in ("", ".blas", ".cubes", ".files", ".obsfile",
                                      ".readings", ".reliability", ".rotations", ".solver",
                                      ".stats", ".text", ".transition")])
#: imported by the command for nothing it does (each costs the start-up; README "Start-up")
NOT_ON_THE_SOLVE_PATH = ("pathlib", "tempfile", "shutil", "statistics", "decimal",
                         "importlib.metadata",
                         "importlib.util", "threadpoolctl", "scipy", "staralign.core.store",
                         "staralign.plugins", "staralign.sim", "staralign.core.procedures",
                         "staralign.core.frames", "staralign.core.camera")


def _new_modules(argv, *files):
    """Modules a command imports beyond what the interpreter's start (site, the editable
    finder) already has: {name: None}; and the command's exit code."""
    code = ("import sys; before = set(sys.modules); from staralign.app import cli\n"
            "try:\n    rc = cli.main(sys.argv[1:])\nexcept SystemExit as exc:\n"
            "    rc = exc.code\n"
            "print(rc, *sorted(set(sys.modules) - before))")
    out = subprocess.run([sys.executable, "-c", code, *argv, *files], capture_output=True,
                         text=True, check=True).stdout.strip().splitlines()[-1].split()
    return int(out[0]), out[1:]


def _under(mods, names):
    return sorted(m for m in mods if any(m == n or m.startswith(n + ".") for n in names))


def test_solve_imports_its_own_modules_and_nothing_it_does_not_use(tmp_path):
    f = tmp_path / "s.json"
    assert cli.main(["simulate", "stage1", "--points", "26", "--seed", "3", "--out",
                     str(f)]) == 0
    rc, mods = _new_modules(["solve"], str(f))
    assert rc == 0
    assert sorted(m for m in mods if m.startswith("staralign")) == SOLVE_MODULES
    assert _under(mods, NOT_ON_THE_SOLVE_PATH) == []
    assert "numpy" in mods and "numpy.random" not in mods  # numpy's own lazy parts stay lazy


def test_help_imports_argparse_and_the_thread_limit_only():
    rc, mods = _new_modules(["--help"])
    assert rc == 0
    assert sorted(m for m in mods if m.startswith("staralign")) == [
        "staralign", "staralign.app", "staralign.app.cli", "staralign.core",
        "staralign.core.blas"]
    assert _under(mods, ("numpy", "json", "dataclasses", *NOT_ON_THE_SOLVE_PATH)) == []


def _load_lean_finder():
    path = ROOT / ".build" / "staralign_finder.py"
    spec = importlib.util.spec_from_file_location("_test_staralign_finder", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run_finder(source: str, where, names):
    """Import ``names`` in ``python -S`` with only the finder ``source`` installed; for each
    its origin and search locations, and whether the finder's start imported pathlib /
    importlib.util."""
    (where / "finder_under_test.py").write_text(source)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import finder_under_test as f; "
            "f.install(); heavy = sorted(m for m in ('pathlib', 'importlib.util', 'contextlib') "
            "if m in sys.modules)\nimport importlib, json\nout = {}\n"
            "for n in sys.argv[2:]:\n    try:\n        m = importlib.import_module(n)\n"
            "    except ImportError as exc:\n        out[n] = type(exc).__name__; continue\n"
            "    out[n] = [m.__spec__.origin, list(getattr(m, '__path__', []) or [])]\n"
            "print(json.dumps([heavy, out]))")
    done = subprocess.run([sys.executable, "-S", "-c", code, str(where), *names],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def test_the_light_editable_finder_maps_as_setuptools_finder_without_its_imports(tmp_path):
    # a tree shaped as ours: mapped packages (one with a sub-package and a module), a data
    # folder without __init__ (a namespace), and the namespace root itself
    src = tmp_path / "src"
    for rel in ("core/__init__.py", "core/solver.py", "app/__init__.py",
                "app/commands/__init__.py", "app/commands/solve.py",
                "resources/__init__.py", "resources/stands/x.json"):
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text("")
    mapping = {f"pkg.{n}": str(src / n) for n in ("core", "app", "resources")}
    namespaces = {"pkg.resources.stands": [str(src / "resources" / "stands")], "pkg": []}
    names = ["pkg", "pkg.core", "pkg.core.solver", "pkg.app.commands.solve",
             "pkg.resources.stands", "pkg.nope", "pkg.core.nope"]
    lean = _load_lean_finder()
    assert lean.usable(mapping)
    assert not lean.usable({"pkg.core": str(src / "engine")})
    # the reference: setuptools' own finder (venv puts setuptools in a 3.11 environment)
    _finder_template = pytest.importorskip("setuptools.command.editable_wheel")._finder_template
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    heavy_ours, ours = _run_finder(lean.lean_finder("__editable__.pkg.finder", mapping,
                                                    namespaces), tmp_path / "a", names)
    heavy_theirs, theirs = _run_finder(_finder_template("__editable__.pkg.finder", mapping,
                                                        namespaces), tmp_path / "b", names)
    assert ours == theirs
    assert ours["pkg.core.solver"][0] == str(src / "core" / "solver.py")
    assert ours["pkg.resources.stands"][1][0] == str(src / "resources" / "stands")
    assert ours["pkg.nope"] == "ModuleNotFoundError"
    assert heavy_ours == [] and "pathlib" in heavy_theirs


def test_this_environment_starts_with_the_light_finder():
    # installed by the build backend (.build/staralign_build.py): Python's start in this
    # environment imports no pathlib / importlib.util (`pip install -e .` again if it does)
    out = subprocess.run([sys.executable, "-c", "import sys; print(sorted(sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    started = ast.literal_eval(out)
    assert "__editable___staralign_0_1_0_finder" in started
    assert _under(started, ("pathlib", "importlib.util", "contextlib")) == [], (
        "installed before the light finder: run `pip install -e .` (or .ci/bootstrap) again")


def test_the_help_formatter_writes_what_argparse_own_writes(monkeypatch):
    # cli._HelpFormatter only tells argparse the terminal width (argparse would import shutil
    # to ask it): every parser's help is the same as with argparse's HelpFormatter
    for columns in ("40", "100", None):
        if columns is None:
            monkeypatch.delenv("COLUMNS", raising=False)
        else:
            monkeypatch.setenv("COLUMNS", columns)
        full = cli.build_parser()
        parsers = [full, *next(a for a in full._actions if a.dest == "command").choices.values()]
        ours = [p.format_help() for p in parsers]
        assert all(p.formatter_class is cli._HelpFormatter for p in parsers[:3])
        for p in parsers:
            if p.formatter_class is cli._HelpFormatter:
                p.formatter_class = argparse.HelpFormatter
        assert [p.format_help() for p in parsers] == ours, columns


def test_the_solvers_cross_product_is_numpys_bit_for_bit():
    import numpy as np
    from staralign.core.solver import _cross3

    rng = np.random.default_rng(5)
    for _ in range(2000):
        a = rng.normal(size=3) * 10.0 ** rng.uniform(-8, 8)
        b = rng.normal(size=3) * 10.0 ** rng.uniform(-8, 8)
        assert np.array_equal(_cross3(a, b), np.cross(a, b)), (a, b)
