"""STL/1 star-tracker driver fuzz campaign (issue 13 item 2): the strategies of
``tests/test_stl1_fuzz.py`` run for many more examples, each exchange classified as

* valid reading: returned and physically possible (on the detector, unit, in front; when the
  script held exactly one valid reply, equal to it);
* clean error: a ``DeviceError`` subclass with a one-line message;
* traceback: any other exception;
* hang: a call taking more than ``HANG_S`` (in memory nothing waits; over the socket the
  command's timeout plus the link's grace plus the pauses in flight);
* silently wrong: an impossible reading accepted, or the one valid reply refused.

    .venv/bin/python tests/bench/bench_fuzz_stl1.py [--full] [--examples N] [--socket-examples M]

Default 1000 in-memory examples (about 2,500 exchanges) + 50 over the socket, ``--full``
5000 + 200. The socket campaign runs in a second process while the in-memory one runs here:
its time is nearly all waiting (timeouts, the pauses in flight, pyserial's 0.3 s pause in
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

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import benchenv  # noqa: E402

RUN = benchenv.start("bench_fuzz_stl1")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from staralign.core import devices as dv  # noqa: E402
from staralign.plugins.serial_star_tracker.driver import SerialStarTracker  # noqa: E402
from test_stl1_fuzz import (  # noqa: E402
    CAMERA,
    ChunkServer,
    ChunkTransport,
    call,
    check_reading,
    exchange,
    line,
    one_line_error,
    session,
    split,
)

HANG_S = 2.0


def classify(tally, kind, seq, expected, fn, hang_s, missed_after=None):
    """``missed_after``: on a real line, a valid reply refused after this long (a deadline
    passed while it was in flight) is a clean timeout, not a wrong refusal."""
    tally["tried"] += 1
    t0 = time.monotonic()
    try:
        got = fn()
    except dv.DeviceError as exc:
        took = time.monotonic() - t0
        late = missed_after is not None and took >= missed_after
        if took > hang_s:
            tally["hang"] += 1
        elif not one_line_error(exc) or (expected is not None and not late):
            tally["silently wrong"] += 1
        else:
            tally["clean error"] += 1
        return
    except Exception:  # noqa: BLE001 - what the campaign counts
        tally["traceback"] += 1
        return
    if time.monotonic() - t0 > hang_s:
        tally["hang"] += 1
        return
    try:
        check_reading(kind, got, seq, expected)
    except AssertionError:
        tally["silently wrong"] += 1
    else:
        tally["valid reading"] += 1


def in_memory(n: int) -> collections.Counter:
    tally: collections.Counter = collections.Counter()

    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(session())
    def run(plan):
        t = ChunkTransport([chunks for _, chunks, _ in plan])
        dev = SerialStarTracker(transport=t, timeout_s=0.2, **CAMERA)
        for k, (kind, _, expected) in enumerate(plan):
            if t.buf or t.pending:
                expected = None
            classify(tally, kind, k + 1, expected, lambda kind=kind: call(dev, kind), HANG_S)

    run()
    return tally


def over_socket(n: int) -> collections.Counter:
    tally: collections.Counter = collections.Counter()
    srv = ChunkServer()
    timeout = 0.15

    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.data())
    def run(data):
        kind = data.draw(st.sampled_from(["CEN", "VEC", "ATT"]))
        reply, expected = data.draw(exchange(kind, 2))
        pieces = [(p, data.draw(st.sampled_from([0.0, 0.0, 0.002, 0.02])))
                  for p in split(data.draw, reply)]
        if sum(p for _, p in pieces) > timeout:
            expected = None
        srv.script.clear()
        srv.script.extend([[(line("ID,1,ACME,ST-9,42,1.0"), 0.0)], pieces])
        dev = SerialStarTracker(port=srv.url, timeout_s=timeout, **CAMERA)
        dev.connect(1.0)
        cmd = {"CEN": dv.ReadStars("centroids", timeout), "VEC": dv.ReadStars("vectors", timeout),
               "ATT": dv.ReadAttitude(timeout)}[kind]
        try:
            classify(tally, kind, 2, expected, lambda: dv.execute(dev, cmd),
                     2 * timeout + 0.02 + 0.5, missed_after=0.9 * timeout)
        finally:
            dev.close()

    try:
        run()
    finally:
        srv.stop()
    return tally


def timed(fn, n: int) -> tuple[collections.Counter, float]:
    t0 = time.monotonic()
    tally = fn(n)
    return tally, time.monotonic() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=None,
                    help="in-memory examples (default 1000, 5000 with --full)")
    ap.add_argument("--socket-examples", type=int, default=None,
                    help="socket examples (default 50, 200 with --full)")
    ap.add_argument("--full", action="store_true",
                    help="the whole campaign (5000 + 200: about 6 minutes; issue 17: every "
                    "bench under 2 minutes by default)")
    args = ap.parse_args()
    if args.examples is None:
        args.examples = 5000 if args.full else 1000
    if args.socket_examples is None:
        args.socket_examples = 200 if args.full else 50
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as ex:
        on_socket = ex.submit(timed, over_socket, args.socket_examples)
        results = [("in memory, split chunks", args.examples, *timed(in_memory, args.examples))]
        results.append(("socket://, split writes with pauses", args.socket_examples,
                        *on_socket.result()))
    cols = ("tried", "valid reading", "clean error", "traceback", "hang", "silently wrong")
    print("| campaign | " + " | ".join(cols) + " | time |")
    print("|---|" + "---|" * (len(cols) + 1))
    bad = 0
    for name, n, tally, took in results:
        print(f"| {name} ({n} examples) | " + " | ".join(str(tally[c]) for c in cols) +
              f" | {took:.1f} s |", flush=True)
        bad += tally["traceback"] + tally["hang"] + tally["silently wrong"]
    RUN.finish()
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
