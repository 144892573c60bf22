"""``staralign export SESSION --out BASE.json``: observation file, results, onboard matrices."""
from __future__ import annotations

import argparse

from staralign.app.commands.sessions import add_db_argument, error, open_db_or_report

EPILOG = """\
files written (BASE is --out without its .json suffix):
  BASE.json           observation file, version 1 (input of `staralign solve`);
                      excluded observations are listed apart under "excluded_observations"
  BASE.results.json   stored results: matrix M[dst <- src], covariance (rad^2, src axes),
                      sigmas and direction/roll (arcsec), quaternion, provenance
  BASE.results.csv    the same, one row per transition
  BASE.onboard.txt    matrices and quaternions (w, x, y, z; scalar first) for onboard
                      software, 12 significant digits, convention written in the file
"""


def _run(args) -> int:
    from staralign.core import export, obsfile
    from staralign.core import store as st

    store = open_db_or_report(args, create=False)
    if store is None:
        return 2
    try:
        sid = store.get_session(args.session).id
        paths = export.export_session(store, sid, args.out)
    except (st.StoreError, obsfile.ObservationFileError) as exc:
        return error(str(exc))
    except OSError as exc:
        return error(f"cannot write {exc.filename or args.out}: {exc.strerror or exc}")
    finally:
        store.close()
    for p in paths.all():
        print(p)
    return 0


def register(sub) -> None:
    p = sub.add_parser("export", help="export a session: observation file, results, onboard "
                       "matrices", description="Export a stored session.", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("session", metavar="SESSION", help="session id (or uuid prefix)")
    add_db_argument(p)
    p.add_argument("--out", required=True, metavar="BASE.json",
                   help="observation file to write; the other files go next to it")
    p.set_defaults(func=_run)
