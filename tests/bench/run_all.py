"""Run every tests/bench/bench_*.py script in turn, in this interpreter's environment."""
import pathlib
import runpy
import sys

here = pathlib.Path(__file__).parent
failed = []
for script in sorted(here.glob("bench_*.py")):
    print(f"\n===== {script.name} =====", flush=True)
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as exc:
        if exc.code not in (0, None):
            failed.append(script.name)
    except Exception as exc:  # report and go on with the next bench
        print(f"{script.name} failed: {exc!r}")
        failed.append(script.name)
sys.exit(1 if failed else 0)
