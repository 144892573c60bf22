"""``staralign scan --simulated``: a crash-safe Stage I op 2a session on the virtual stand.

Every observation is stored in its own durable transaction before it is acknowledged (with
``--json-lines``: one JSON line per observation, flushed, printed only after the commit). A
scan killed at any moment is continued with ``staralign resume SESSION``.
"""
from __future__ import annotations

import json
import sys

from staralign.app.commands import _argtypes
from staralign.app.commands.sessions import add_db_argument, error, open_db_or_report


def _printer(json_lines: bool):
    def on_obs(ev) -> None:
        if json_lines:
            sys.stdout.write(json.dumps(ev.as_json(), separators=(",", ":")) + "\n")
        else:
            o = ev.observation
            what = o.get("target") or (f"{o.get('frame')} {o.get('face')}"
                                       if ev.type == "autocollimation" else
                                       f"point {o.get('point')}")
            sys.stdout.write(f"[{ev.done:>3}/{ev.total}] step {ev.step:>3} {ev.type:<15} "
                             f"{o.get('theodolite', '')} -> {what}: hz {o['hz_deg']:.6f} "
                             f"v {o['v_deg']:.6f} (stored)\n")
        sys.stdout.flush()
    return on_obs


def _run_session(store, sid: int, sim, *, delay: float, json_lines: bool) -> int:
    from staralign.core.devices import DeviceError
    from staralign.core.runner import ScanRunner
    from staralign.core.session_solve import solve_and_store

    runner = ScanRunner(store, sid, sim.procedure, sim.measure,
                        on_observation=_printer(json_lines), delay=delay,
                        on_finished=solve_and_store)
    sim.connect()
    try:
        out = runner.run()
    except DeviceError as exc:
        return error(f"device failure, session {sid} left interrupted "
                     f"(continue with `staralign resume {sid}`): {exc}")
    finally:
        sim.close()
    summary = {"session": sid, "status": out.status, "taken_now": out.taken_now,
               "stored": out.done, "planned": out.total, "results": len(out.results)}
    if out.error:
        summary["note"] = out.error
    if json_lines:
        print(json.dumps({"summary": summary}), flush=True)
    else:
        print(f"session {sid}: {out.status}, {out.done}/{out.total} observations stored "
              f"({out.taken_now} now), {len(out.results)} results", flush=True)
    return 0 if out.status == "complete" else 1


def _scan(args) -> int:
    import getpass

    from staralign.sim import virtual as vs

    if not args.simulated:
        return error("only --simulated scans are available from the command line so far "
                     "(real devices: use the GUI or `staralign device`)")
    if not 5 <= args.points <= 30:
        return error(f"--points must be between 5 and 30 (a cross of 1 degree nodes inside "
                     f"the field of view; the paper uses 14 to 26), got {args.points}")
    if args.delay < 0:
        return error("--delay must not be negative")
    store = open_db_or_report(args, create=True)
    if store is None:
        return 2
    try:
        params = vs.simulated_params(seed=args.seed, points=args.points, delay=args.delay)
        sim = vs.VirtualStandSession.build(params)
        inst = [(e.id, store.upsert_instrument(e.kind, e.model, e.serial,
                                               verification_due=e.verification_due or None))
                for e in sim.equipment()]
        sid = store.create_session(
            operator=args.operator or _user(getpass), stand=sim.layout.meta["stand"],
            operation=vs.SIM_OPERATION, setup=sim.setup, params=params,
            planned_steps=sim.procedure.total, instruments=inst)
        if args.json_lines:
            print(json.dumps({"session": sid, "planned": sim.procedure.total,
                              "note": sim.device_note}), flush=True)
        else:
            print(f"session {sid}: {sim.procedure.total} steps planned; {sim.device_note}",
                  flush=True)
        return _run_session(store, sid, sim, delay=args.delay, json_lines=args.json_lines)
    finally:
        store.close()


def resume(args) -> int:
    """``staralign resume SESSION``: continue from the first step not yet stored."""
    from staralign.core import store as st
    from staralign.sim import virtual as vs

    store = open_db_or_report(args, create=False)
    if store is None:
        return 2
    try:
        try:
            sess = store.get_session(args.session)
        except st.StoreError as exc:
            return error(str(exc))
        params = sess.params or {}
        if params.get("kind") != vs.SIM_PARAMS_KIND:
            return error(f"session {sess.id} was not recorded by `staralign scan --simulated`; "
                         "resume it from the GUI with its devices connected")
        if sess.effective_status == "complete":
            return error(f"session {sess.id} is already complete")
        try:
            store.claim_session(sess.id)
        except st.StoreError as exc:
            return error(str(exc))
        sim = vs.VirtualStandSession.build(params)
        delay = params.get("delay", 0.0) if args.delay is None else args.delay
        if args.json_lines:
            print(json.dumps({"session": sess.id, "planned": sim.procedure.total,
                              "stored": sess.n_observations, "resume": True}), flush=True)
        else:
            print(f"session {sess.id}: resuming, {sess.n_observations}/{sim.procedure.total} "
                  "already stored", flush=True)
        return _run_session(store, sess.id, sim, delay=delay, json_lines=args.json_lines)
    finally:
        store.close()


def _user(getpass) -> str:
    try:
        return getpass.getuser()
    except Exception:
        return "operator"


def register(sub) -> None:
    p = sub.add_parser("scan", help="run a crash-safe scan session (simulated stand)",
                       description="Run a complete Stage I op 2a session (mutual sightings, "
                       "autocollimations on the instrument and bracket cubes, the crosshair "
                       "scan), storing each observation durably before acknowledging it. "
                       "Continue an interrupted session with `staralign resume SESSION`.")
    p.add_argument("--simulated", action="store_true",
                   help="use the virtual stand and simulated devices")
    add_db_argument(p)
    p.add_argument("--points", type=int, default=14, metavar="N",
                   help="crosshair scan nodes, 1 degree apart, 5 to 30 (default 14)")
    p.add_argument("--seed", type=_argtypes.seed, default=0, metavar="S",
                   help="seed of the simulated stand and its noise (default 0)")
    p.add_argument("--delay", type=_argtypes.nonneg_float, default=0.0, metavar="SECONDS",
                   help="pause before each observation (default 0)")
    p.add_argument("--operator", default=None, help="operator name (default: login name)")
    p.add_argument("--json-lines", action="store_true",
                   help="print one JSON line per observation (with its step and type), "
                   "flushed, only after it is durably stored")
    p.set_defaults(func=_scan)
