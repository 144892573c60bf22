"""``staralign report SESSION --pdf OUT``: the calibration report of a stored session."""
from __future__ import annotations

from staralign.app.commands.sessions import add_db_argument, error, open_db_or_report


def _run(args) -> int:
    import os

    from staralign.core import store as st

    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    store = open_db_or_report(args, create=False)
    if store is None:
        return 2
    try:
        from staralign.app import report

        sid = store.get_session(args.session).id
        data = report.report_data(store, sid)
        pages = report.render_pdf(data, args.pdf)
    except st.StoreError as exc:
        return error(str(exc))
    except OSError as exc:
        return error(f"cannot write {args.pdf}: {exc.strerror or exc}")
    finally:
        store.close()
    print(f"{args.pdf}: {pages} pages")
    return 0


def register(sub) -> None:
    p = sub.add_parser("report", help="write the calibration report (PDF) of a session",
                       description="Calibration report: stand, instruments and serials, "
                       "operator, dates, each transition with angles in DMS and sigmas, "
                       "adjustment, loop checks, budget prediction vs achieved sigma, residual "
                       "table and crosshair residual plot, signature lines.")
    p.add_argument("session", metavar="SESSION", help="session id (or uuid prefix)")
    add_db_argument(p)
    p.add_argument("--pdf", required=True, metavar="OUT", help="PDF file to write")
    p.set_defaults(func=_run)
