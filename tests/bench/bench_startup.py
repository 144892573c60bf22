"""Bench: start-up of the installed ``staralign`` script, now vs an anchor commit (issue 17 item 4).

    .venv/bin/python tests/bench/bench_startup.py [--rounds 7] [--now HEAD] [--anchor C]

What a user (and CI) runs is the installed script: the interpreter, ``site`` with every ``.pth``
file of the environment (setuptools' ``distutils-precedence.pth``, the editable install's
finder), the entry-point script, then the command. This bench builds that whole path twice in
a temporary folder, for two whole source trees extracted with ``git archive``: ``--now``
(default HEAD) and ``--anchor`` (default: the commit before this round's start-up work,
2026-12-17). Each gets an environment of its own (``venv`` without pip; a ``.pth`` line puts
this environment's site-packages behind it, whose ``.pth`` files are not run) holding the
editable finder its tree's build backend writes (the light one of ``.build/staralign_finder.py``
when the tree has it, else setuptools' own, from this environment's setuptools), mapped onto
the extracted tree, a copy of ``distutils-precedence.pth`` and the ``staralign`` script as pip
writes it.

Fresh processes, interleaved round by round, ``PYTHONDONTWRITEBYTECODE=1`` as in CI, a 26-point
simulated Stage I session; median (min - max) wall time and median CPU time of each:

* floors: ``python -c pass`` (this environment's interpreter with its site) and
  ``python -c "import numpy"`` (one BLAS thread, as the CLI sets),
* ``staralign --help`` and ``staralign solve FILE`` of both trees, first with the sources
  compiled at every run (a checkout no one byte-compiled), then byte-compiled as
  ``.ci/bootstrap`` leaves them (``compileall``),
* this checkout's own ``staralign`` script (its tree's ``__pycache__`` as found; the bench says
  how many of the solve's modules it compiles).

Prints the load average before and after, the thread settings, whether the trees' outputs are
identical, and one line per README figure with its target. About 20 s on a quiet machine
(30 s at load 6); ``--instructions`` also counts each command's instructions with valgrind.
On a loaded machine the wall times wait for a core (wall 2-3x the CPU time at load 6): the CPU
times, the minima and the instruction counts are disturbed far less.
"""
from __future__ import annotations

import argparse
import ast
import importlib.util
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import venv

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ANCHOR = "9619162"  # before the light editable finder, the pathlib-free solve (2026-12-17)
PACKAGES = ("app", "core", "plugins", "resources", "sim")
TARGETS = {"--help": 0.1, "solve FILE": 0.3}
SITE = next(p for p in sys.path if p.endswith("site-packages"))
FINDER = "__editable___staralign_0_1_0_finder"


def _extract(commit: str, where: str) -> str:
    os.makedirs(where)
    arch = subprocess.run(["git", "-C", ROOT, "archive", commit, *PACKAGES, ".build"],
                          capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", where], input=arch, check=True)
    return where


def _installed_mapping() -> tuple[str, dict, dict]:
    """This environment's editable mapping: its root folder, MAPPING and NAMESPACES."""
    with open(os.path.join(SITE, FINDER + ".py"), encoding="utf-8") as fh:
        found = {n.target.id: ast.literal_eval(n.value) for n in ast.parse(fh.read()).body
                 if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}
    root = os.path.dirname(found["MAPPING"]["staralign.app"])
    return root, found["MAPPING"], found["NAMESPACES"]


def _finder_source(tree: str) -> tuple[str, str]:
    """The finder module the tree's build backend installs, mapped onto ``tree``, and which."""
    root, mapping, namespaces = _installed_mapping()

    def moved(p: str) -> str:
        return tree + p[len(root):] if p.startswith(root) else p

    mapping = {k: moved(v) for k, v in mapping.items()}
    namespaces = {k: [moved(p) for p in v] for k, v in namespaces.items()}
    name = "__editable__.staralign-0.1.0.finder"
    own = os.path.join(tree, ".build", "staralign_finder.py")
    if os.path.exists(own):
        spec = importlib.util.spec_from_file_location("_bench_staralign_finder", own)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        if mod.usable(mapping):
            return mod.lean_finder(name, mapping, namespaces), "light finder"
    from setuptools import __version__
    from setuptools.command.editable_wheel import _finder_template

    return _finder_template(name, mapping, namespaces), f"setuptools {__version__} finder"


def _environment(where: str, tree: str) -> tuple[str, str]:
    """A venv whose site runs the tree's editable finder; its ``staralign`` script."""
    venv.create(where, with_pip=False, symlinks=True)
    py = os.path.join(where, "bin", "python")
    site = subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          capture_output=True, text=True, check=True).stdout.strip()
    with open(os.path.join(site, "00-bench-site-packages.pth"), "w") as fh:
        fh.write(SITE + "\n")
    source, kind = _finder_source(tree)
    with open(os.path.join(site, FINDER + ".py"), "w") as fh:
        fh.write(source)
    subprocess.run([py, "-m", "py_compile", os.path.join(site, FINDER + ".py")], check=True)
    for pth in ("__editable__.staralign-0.1.0.pth", "distutils-precedence.pth"):
        with open(os.path.join(SITE, pth)) as src, open(os.path.join(site, pth), "w") as dst:
            dst.write(src.read())
    script = os.path.join(where, "bin", "staralign")
    with open(os.path.join(os.path.dirname(sys.executable), "staralign")) as fh:
        body = fh.read().split("\n", 1)[1]
    with open(script, "w") as fh:
        fh.write(f"#!{py}\n{body}")
    os.chmod(script, 0o755)
    return script, kind


def _pyc_valid(source: str) -> bool:
    """Whether the interpreter would load ``source`` from its ``__pycache__`` (the source's
    mtime and size recorded in the pyc's header) instead of compiling it."""
    try:
        with open(importlib.util.cache_from_source(source), "rb") as fh:
            head = fh.read(16)
    except OSError:
        return False
    st = os.stat(source)
    return (head[:4] == importlib.util.MAGIC_NUMBER and int.from_bytes(head[4:8], "little") == 0
            and int.from_bytes(head[8:12], "little") == int(st.st_mtime) & 0xFFFFFFFF
            and int.from_bytes(head[12:16], "little") == st.st_size & 0xFFFFFFFF)


def _compiled_state(script: str, session: str, env: dict) -> str:
    """How many of the modules ``script solve`` imports from its tree have a valid pyc."""
    code = ("import runpy, sys\nsys.argv = [sys.argv[1], 'solve', sys.argv[2]]\n"
            "try:\n    runpy.run_path(sys.argv[0], run_name='__main__')\nexcept SystemExit:\n"
            "    pass\nprint(*[m.__spec__.origin for m in list(sys.modules.values()) if "
            "m.__name__.startswith('staralign.') and getattr(m.__spec__, 'has_location', "
            "False)], sep='\\n', file=sys.stderr)")
    with open(script) as fh:
        py = fh.readline()[2:].strip()
    ours = subprocess.run([py, "-c", code, script, session], capture_output=True, text=True,
                          env=env, check=True).stderr.split("\n")
    ours = [p for p in ours if p.endswith(".py")]
    return f"{sum(map(_pyc_valid, ours))} of the {len(ours)} modules of ours solve imports " \
           "with an up-to-date pyc"


def _instructions(cmd: list[str], env: dict, cwd: str) -> float:
    """Instructions the command executes (valgrind's cachegrind without cache simulation)."""
    err = subprocess.run(["valgrind", "--tool=cachegrind", "--cache-sim=no",
                          "--cachegrind-out-file=/dev/null", *cmd], capture_output=True,
                         text=True, cwd=cwd, env=env, check=True).stderr
    line = next(ln for ln in err.splitlines() if "I   refs:" in ln or "I refs:" in ln)
    return float(line.split(":")[1].replace(",", ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--now", default="HEAD", help="the commit measured as 'now'")
    ap.add_argument("--anchor", default=ANCHOR)
    ap.add_argument("--instructions", action="store_true",
                    help="also count each command's instructions once (valgrind; the load does "
                         "not change them; ~2 min)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="staralign-startup-") as tmp:
        return _run(args, tmp)


def _run(args, tmp: str) -> int:
    session = os.path.join(tmp, "s26.json")
    py = sys.executable
    here = os.path.join(os.path.dirname(py), "staralign")
    base = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    base.pop("PYTHONPATH", None)
    subprocess.run([here, "simulate", "stage1", "--points", "26", "--seed", "3", "--out",
                    session], check=True, capture_output=True, env=base)
    trees, scripts, kinds = {}, {}, {}
    for label, commit in (("now", args.now), ("anchor", args.anchor)):
        trees[label] = _extract(commit, os.path.join(tmp, f"{label}-src"))
        scripts[label], kinds[label] = _environment(os.path.join(tmp, f"{label}-env"),
                                                    trees[label])
    blas1 = {**base, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    floors = {"python -c pass": ([py, "-c", "pass"], base),
              "python -c 'import numpy'": ([py, "-c", "import numpy"], blas1)}
    commands = {"--help": ["--help"], "solve FILE": ["solve", session]}
    checkout_state = _compiled_state(here, session, base)
    modes = ("sources compiled every run", "byte-compiled (as .ci/bootstrap leaves them)")
    load0 = os.getloadavg()
    results: dict[str, dict[str, tuple[list, list]]] = {}
    outs = {}
    counts: dict[str, dict[str, float]] = {}
    t_start = time.perf_counter()
    for mode in modes:
        if mode.startswith("byte"):
            for tree in trees.values():
                subprocess.run([py, "-m", "compileall", "-q", *(os.path.join(tree, p)
                                for p in PACKAGES if p != "resources")],
                               check=True, capture_output=True)
        cases = dict(floors)
        for what, extra in commands.items():
            for label in ("now", "anchor"):
                cases[f"{what}, {label}"] = ([scripts[label], *extra], base)
            if mode == modes[0]:
                cases[f"{what}, this checkout's script"] = ([here, *extra], base)
        times = {k: ([], []) for k in cases}
        for _ in range(args.rounds):
            for k, (cmd, env) in cases.items():
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                out = subprocess.run(cmd, check=True, capture_output=True, cwd=tmp,
                                     env=env).stdout
                outs[chr(0) if k == "solve FILE, this checkout's script" else k] = out
                times[k][0].append(time.perf_counter() - t0)
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                times[k][1].append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        results[mode] = times
        if args.instructions:
            counts[mode] = {k: _instructions(cmd, env, tmp) for k, (cmd, env) in cases.items()
                            if "this checkout" not in k}
    load1 = os.getloadavg()
    threads = ", ".join(f"{v}={os.environ[v]}" for v in ("OPENBLAS_NUM_THREADS",
                                                         "OMP_NUM_THREADS")
                        if v in os.environ) or "thread variables unset (the CLI sets 1)"
    print(f"{os.cpu_count()} cores; load average {load0[0]:.2f} before, {load1[0]:.2f} after "
          f"({time.perf_counter() - t_start:.0f} s of runs); {threads}; "
          f"PYTHONDONTWRITEBYTECODE=1; median of {args.rounds} interleaved rounds")
    print(f"now = {args.now} ({kinds['now']}), anchor = {args.anchor} ({kinds['anchor']}); "
          f"this checkout's script: {here} ({checkout_state})")
    print("solve output identical: now and anchor "
          f"{outs['solve FILE, now'] == outs['solve FILE, anchor']}, now and this checkout "
          f"{outs['solve FILE, now'] == outs[chr(0)]}")
    summary = []
    for mode, times in results.items():
        print(f"\n{mode}:\n")
        print("| command | median wall | min - max | median CPU |")
        print("|---|---|---|---|")
        for k, (wall, cpu) in times.items():
            print(f"| {k} | {statistics.median(wall):.3f} s | {min(wall):.3f} - "
                  f"{max(wall):.3f} s | {statistics.median(cpu):.3f} s |")
        floor = statistics.median(times["python -c pass"][0])
        for what, target in TARGETS.items():
            n = statistics.median(times[f"{what}, now"][0])
            a = statistics.median(times[f"{what}, anchor"][0])
            nc = statistics.median(times[f"{what}, now"][1])
            ac = statistics.median(times[f"{what}, anchor"][1])
            nm = min(times[f"{what}, now"][0])
            am = min(times[f"{what}, anchor"][0])
            summary.append(
                f"installed `staralign {what}`, {mode}: {n:.3f} s (min {nm:.3f} s, CPU "
                f"{nc:.3f} s) vs anchor {a:.3f} s (min {am:.3f} s, CPU {ac:.3f} s), "
                f"{a / n:.2f}x (CPU {ac / nc:.2f}x); {n - floor:.3f} s above `python -c pass`; "
                f"target < {target} s: {'met' if n < target else 'NOT met'}")
    for mode, got in counts.items():
        print(f"\ninstructions executed (valgrind), {mode}: "
              + "; ".join(f"{k} {n / 1e6:.0f} M" for k, n in got.items()))
    print()
    for line in summary:
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
