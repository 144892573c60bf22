"""GeoCOM driver fuzz campaign (issue 13 item 2, issue 12): the strategies of
``tests/test_geocom_fuzz.py`` run for many more examples, each driver call classified as

* valid result: returned, valid (angles in range, face agreeing with V, printable identity),
  and the honest one whenever no reply carrying the request's own id was tampered with;
* clean error: a ``DeviceError`` subclass with a one-line message;
* traceback: any other exception;
* hang: a call whose simulated time passed its timeout, the garbage grace, one port poll
  and the chunk in flight (in memory) or that took over 1 s of real time (socket);
* silently wrong: a wrong or invalid result, or a call refused although every request of it
  met a clean line (nothing pending, only the honest reply).

    .venv/bin/python tests/bench/bench_fuzz_geocom.py [--full] [--examples N] [--socket-examples M]

Default 4000 in-memory + 50 socket sequences (about 11,000 + 140 driver calls), ``--full``
20000 + 200. The socket campaign runs in a second process while the in-memory one runs here:
its time is nearly all waiting (the driver's 0.1 s timeouts and pyserial's 0.3 s pause in
closing a ``socket://`` port), so the two overlap (issue 17: every bench under 2 minutes).
"""
from __future__ import annotations

import argparse
import collections
import concurrent.futures
import multiprocessing as mp
import pathlib
import sys
import time
import types
from unittest import mock

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import benchenv  # noqa: E402

RUN = benchenv.start("bench_fuzz_geocom")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from staralign.core import devices as dv  # noqa: E402
from staralign.plugins import transport as transport_mod  # noqa: E402
from staralign.plugins.leica_geocom.driver import LeicaGeoCOMTheodolite  # noqa: E402
from staralign.plugins.transport import SerialTransport  # noqa: E402
from test_geocom_fuzz import (  # noqa: E402
    BYTE_S,
    OPS,
    PLAN,
    SOCKET_PLAN,
    TIMEOUT,
    Clock,
    FuzzLine,
    _SplitServer,
    check_result,
    do_op,
    one_line,
)

COLS = ("tried", "valid result", "clean error", "traceback", "hang", "silently wrong")


def classify(tally, th, line, op, timeout, elapsed, hang) -> None:
    tally["tried"] += 1
    n0 = len(line.honest)
    t0 = elapsed()
    try:
        got = do_op(th, op, timeout)
    except dv.DeviceError as exc:
        if elapsed() - t0 > hang(len(line.honest) - n0):
            tally["hang"] += 1
        elif not one_line(exc) or (len(line.clean) > n0 and all(line.clean[n0:])):
            tally["silently wrong"] += 1
        else:
            tally["clean error"] += 1
        return
    except Exception:  # noqa: BLE001 - what the campaign counts
        tally["traceback"] += 1
        return
    if elapsed() - t0 > hang(len(line.honest) - n0):
        tally["hang"] += 1
        return
    try:
        check_result(op, got, line, n0)
    except AssertionError:
        tally["silently wrong"] += 1
    else:
        tally["valid result"] += 1


def in_memory(n: int) -> collections.Counter:
    tally: collections.Counter = collections.Counter()

    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(plans=st.lists(PLAN, max_size=12), splits=st.lists(st.integers(1, 64), max_size=12),
           ops=OPS)
    def run(plans, splits, ops):
        clock = Clock()
        line = FuzzLine(plans, splits, clock, events=False)
        t = SerialTransport(dv.TransportSettings(port="fuzz", timeout_s=TIMEOUT),
                            line_gap_s=TIMEOUT)
        t._ser = line
        line.transport = t
        with mock.patch.object(transport_mod, "time",
                               types.SimpleNamespace(monotonic=clock.monotonic)):
            th = LeicaGeoCOMTheodolite(port="fuzz", timeout_s=TIMEOUT, transport=t)
            for op in ops:
                classify(tally, th, line, op, TIMEOUT, clock.monotonic,
                         lambda k: max(k, 1) * (2 * TIMEOUT + 0.05 + 4096 * BYTE_S))

    run()
    return tally


def over_socket(n: int) -> collections.Counter:
    tally: collections.Counter = collections.Counter()
    timeout = 0.1

    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(plans=st.lists(SOCKET_PLAN, max_size=6), ops=OPS)
    def run(plans, ops):
        srv = _SplitServer(plans, [], gap_s=0.002)
        th = LeicaGeoCOMTheodolite(port=f"socket://127.0.0.1:{srv.port}", timeout_s=timeout)
        try:
            for op in ["connect", *ops]:
                classify(tally, th, srv.line, op, timeout, time.monotonic, lambda k: 1.0)
        finally:
            th.close()
            srv.close()
        if srv.error is not None:
            tally["traceback"] += 1  # the fake instrument's, counted so it is not hidden

    run()
    return tally


def timed(fn, n: int) -> tuple[collections.Counter, float]:
    t0 = time.monotonic()
    tally = fn(n)
    return tally, time.monotonic() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=None,
                    help="in-memory sequences (default 4000, 20000 with --full)")
    ap.add_argument("--socket-examples", type=int, default=None,
                    help="socket sequences (default 50, 200 with --full)")
    ap.add_argument("--full", action="store_true",
                    help="the whole campaign (20000 + 200: about 7 minutes; issue 17: "
                    "every bench under 2 minutes by default)")
    args = ap.parse_args()
    if args.examples is None:
        args.examples = 20000 if args.full else 4000
    if args.socket_examples is None:
        args.socket_examples = 200 if args.full else 50
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as ex:
        on_socket = ex.submit(timed, over_socket, args.socket_examples)
        results = [("SerialTransport, fake port, simulated clock", args.examples,
                    *timed(in_memory, args.examples))]
        results.append(("socket://, split writes 2 ms apart", args.socket_examples,
                        *on_socket.result()))
    print("| campaign | " + " | ".join(COLS) + " | time |")
    print("|---|" + "---|" * (len(COLS) + 1))
    bad = 0
    for name, n, tally, took in results:
        print(f"| {name} ({n} sequences) | " + " | ".join(str(tally[c]) for c in COLS) +
              f" | {took:.0f} s |", flush=True)
        bad += tally["traceback"] + tally["hang"] + tally["silently wrong"]
    RUN.finish()
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
