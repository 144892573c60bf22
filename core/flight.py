"""Stage III: flight calibration from simultaneous star-tracker attitudes and angular rates.

File format (CSV, UTF-8), a header comment block then a column row::

    # staralign-flight v1
    # time_unit: s                      (s, ms, us, min)
    # quat_order: scalar_last           (or scalar_first)
    # trackers: st1,st2
    # gyros: gyro1                      (optional)
    # rate_unit: deg/s                  (rad/s, deg/s, arcsec/s; for rate columns)
    # frame: M[int <- inertial]         (or M[inertial <- int]: quaternions inverted)
    # truth: {...JSON...}               (optional, written by staralign.sim.flight; not used
                                        by the estimates)
    time,st1.q0,st1.q1,st1.q2,st1.q3,st2.q0,...,gyro1.wx,gyro1.wy,gyro1.wz

Quaternion columns are ``<tracker>.q0..q3`` in the declared order, or named ``.qw .qx .qy .qz``.
A quaternion ``q`` of tracker ``k`` is the rotation whose matrix (Hamilton convention, as
``scipy.spatial.transform.Rotation.from_quat(q).as_matrix()``) is ``M[int_k <- inertial]``
(with ``frame: M[inertial <- int]`` it is the inverse). An empty cell means no sample of that
instrument in that row. Rate columns ``<name>.wx/.wy/.wz`` hold an angular-rate vector in that
instrument's own frame (a gyro, or a tracker's own rate output). Header values can also be
given as options; a conflict is an error.

Estimates follow the small-rotation convention of :mod:`staralign.core.rotations`: for
``M = M[dst <- src]`` the covariance is of ``d`` with ``M_true = exp([d]x) @ M_hat`` (dst axes).

Star-tracker errors are correlated in time (a tracker sees the same stars for minutes), so the
mean of N samples is not sqrt(N) better than one: the per-axis effective sample size
``N_eff = N / tau`` comes from the autocorrelation of the residual series
(:func:`sample_size`, Geyer's initial positive sequence), and covariances use it, times a
small-sample factor ``sqrt(nu/(nu-2))`` for the scatter of that estimate when the data span only
a few tens of correlation times (:class:`SampleSize`).
"""
from __future__ import annotations

import csv
import io
import json
import math
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from staralign.core.rotations import ARCSEC, DEG
from staralign.core.transition import Transition

if TYPE_CHECKING:      # scipy.spatial is imported where it is used: the operation plugins
    from scipy.spatial.transform import Rotation  # import this module at start-up

MAGIC = "staralign-flight"
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0}
RATE_UNITS = {"rad/s": 1.0, "deg/s": DEG, "arcsec/s": ARCSEC}
QUAT_ORDERS = ("scalar_first", "scalar_last")
UNIT_TOL = 1e-3  #: a quaternion with |norm - 1| above this is rejected


class FlightFormatError(ValueError):
    """A flight CSV is malformed; the message names the line (and column)."""


class FlightDataError(ValueError):
    """The data do not support the estimate (too few common samples, no motion...)."""


@dataclass
class AttitudeSeries:
    name: str
    t: np.ndarray  #: seconds, strictly increasing
    rot: Rotation  #: matrices M[int <- inertial]


@dataclass
class RateSeries:
    name: str
    t: np.ndarray
    w: np.ndarray  #: (N, 3) rad/s in the instrument's frame


@dataclass
class FlightData:
    header: dict
    trackers: dict[str, AttitudeSeries]
    rates: dict[str, RateSeries]  #: gyros, and trackers' own rate columns
    gyros: list[str]
    truth: dict | None = None
    source: str = ""


# --------------------------------------------------------------------------- reading

def _parse_header_line(text: str, header: dict, lineno: int) -> None:
    body = text.lstrip("#").strip()
    if not body:
        return
    if body.startswith(MAGIC):
        ver = body[len(MAGIC):].strip()
        if ver != "v1":
            raise FlightFormatError(f"line {lineno}: unsupported format version {ver!r} "
                                    "(expected 'staralign-flight v1')")
        header["version"] = 1
        return
    if ":" not in body:
        return  # a free comment
    key, val = (x.strip() for x in body.split(":", 1))
    key = key.lower()
    if key == "truth":
        try:
            header["truth"] = json.loads(val)
        except json.JSONDecodeError as exc:
            raise FlightFormatError(f"line {lineno}: truth is not valid JSON: {exc}") from None
    elif key in ("trackers", "gyros"):
        header[key] = [x.strip() for x in val.split(",") if x.strip()]
    else:
        header[key] = val


def _resolve(header: dict, key: str, option, allowed=None, lineno=None):
    val = header.get(key)
    if option is not None:
        if val is not None and val != option:
            raise FlightFormatError(f"header says {key}: {val}, option says {option!r}")
        val = option
    if val is not None and allowed is not None and val not in allowed:
        raise FlightFormatError(f"{key} {val!r} is not one of {', '.join(allowed)}")
    return val


FRAMES = ("M[int <- inertial]", "M[inertial <- int]")


def _frame_key(text: str) -> str:
    return text.replace(" ", "").lower()


def parse_flight_csv(text: str, *, quat_order: str | None = None, time_unit: str | None = None,
                     rate_unit: str | None = None, trackers: Sequence[str] | None = None,
                     gyros: Sequence[str] | None = None, frame: str | None = None,
                     source: str = "<text>") -> FlightData:
    """Parse the flight CSV text; see the module docstring. Errors name the line.

    Options override nothing: an option that conflicts with the header is an error. ``frame``
    (header ``# frame:``) is ``M[int <- inertial]`` (default) or ``M[inertial <- int]`` (the
    quaternions are then inverted on reading); ``trackers`` / ``gyros`` name the instruments."""
    header: dict = {}
    lines = text.splitlines()
    col_line = None
    for i, line in enumerate(lines, 1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            _parse_header_line(s, header, i)
            continue
        col_line = i
        break
    if col_line is None:
        raise FlightFormatError(f"{source}: no column row (expected e.g. 'time,st1.q0,...')")
    qo = _resolve(header, "quat_order", quat_order, QUAT_ORDERS)
    tu = _resolve(header, "time_unit", time_unit, tuple(TIME_UNITS)) or "s"
    ru = _resolve(header, "rate_unit", rate_unit, tuple(RATE_UNITS)) or "rad/s"
    hframe = header.get("frame")
    if frame is not None and hframe is not None and _frame_key(frame) != _frame_key(hframe):
        raise FlightFormatError(f"header says frame: {hframe}, option says {frame!r}")
    frame = frame if frame is not None else hframe
    if frame is not None and _frame_key(frame) not in {_frame_key(f) for f in FRAMES}:
        raise FlightFormatError(f"frame {frame!r} is not supported: quaternions must give "
                                f"{FRAMES[0]} or {FRAMES[1]}")
    invert = frame is not None and _frame_key(frame) == _frame_key(FRAMES[1])
    if trackers and header.get("trackers") and list(trackers) != header["trackers"]:
        raise FlightFormatError(f"header says trackers: {','.join(header['trackers'])}, option "
                                f"says {','.join(trackers)}")
    if gyros and header.get("gyros") and list(gyros) != header["gyros"]:
        raise FlightFormatError(f"header says gyros: {','.join(header['gyros'])}, option "
                                f"says {','.join(gyros)}")
    cols = [c.strip() for c in next(csv.reader([lines[col_line - 1]]))]
    if len(set(cols)) != len(cols):
        dup = sorted({c for c in cols if cols.count(c) > 1})
        raise FlightFormatError(f"line {col_line}: duplicate column(s) {dup}")
    tcols = [i for i, c in enumerate(cols) if c.lower() in ("time", "t")]
    if len(tcols) != 1:
        raise FlightFormatError(f"line {col_line}: need exactly one time column ('time'), "
                                f"got columns {cols}")
    tcol = tcols[0]
    groups: dict[str, dict[str, int]] = {}
    for i, c in enumerate(cols):
        if i == tcol:
            continue
        if "." not in c:
            raise FlightFormatError(f"line {col_line}: column {c!r} is not '<instrument>.<q0|"
                                    "q1|q2|q3|qw|qx|qy|qz|wx|wy|wz>'")
        inst, comp = c.rsplit(".", 1)
        if comp not in ("q0", "q1", "q2", "q3", "qw", "qx", "qy", "qz", "wx", "wy", "wz"):
            raise FlightFormatError(f"line {col_line}: column {c!r}: unknown component "
                                    f"{comp!r}")
        groups.setdefault(inst, {})[comp] = i
    quat_idx: dict[str, list[int]] = {}
    rate_idx: dict[str, list[int]] = {}
    for inst, g in groups.items():
        qs = [k for k in g if k.startswith("q")]
        ws = [k for k in g if k.startswith("w")]
        if qs:
            if set(qs) == {"q0", "q1", "q2", "q3"}:
                if qo is None:
                    raise FlightFormatError(f"{inst}: quaternion columns q0..q3 need a declared "
                                            "quat_order (header '# quat_order: scalar_last' or "
                                            "option)")
                order = ["q0", "q1", "q2", "q3"]
                if qo == "scalar_first":  # to scipy's scalar-last
                    order = ["q1", "q2", "q3", "q0"]
                quat_idx[inst] = [g[k] for k in order]
            elif set(qs) == {"qw", "qx", "qy", "qz"}:
                quat_idx[inst] = [g[k] for k in ("qx", "qy", "qz", "qw")]
            else:
                raise FlightFormatError(f"line {col_line}: {inst}: quaternion columns must be "
                                        f"q0..q3 or qw,qx,qy,qz, got {sorted(qs)}")
        if ws:
            if set(ws) != {"wx", "wy", "wz"}:
                raise FlightFormatError(f"line {col_line}: {inst}: rate columns must be wx, wy, "
                                        f"wz, got {sorted(ws)}")
            rate_idx[inst] = [g[k] for k in ("wx", "wy", "wz")]
    declared = list(trackers) if trackers else header.get("trackers")
    if declared:
        missing = [k for k in declared if k not in quat_idx]
        if missing:
            raise FlightFormatError(f"declared tracker(s) {missing} have no quaternion columns")
        extra = [k for k in quat_idx if k not in declared]
        if extra:
            raise FlightFormatError(f"quaternion columns for undeclared instrument(s) {extra}")
    else:
        declared = list(quat_idx)
    if not declared:
        raise FlightFormatError(f"line {col_line}: no quaternion columns")
    gyros = list(gyros or header.get("gyros") or [k for k in rate_idx if k not in quat_idx])
    for gname in gyros:
        if gname not in rate_idx:
            raise FlightFormatError(f"declared gyro {gname!r} has no wx,wy,wz columns")

    tscale = TIME_UNITS[tu]
    rscale = RATE_UNITS[ru]
    body = lines[col_line:]
    read = _read_rows_fast(body, len(cols), tcol, tscale, rscale, quat_idx, rate_idx, declared)
    if read is None:  # a row the arrays cannot take: read line by line, naming the first fault
        read = _read_rows(body, col_line, cols, tcol, tscale, rscale, quat_idx, rate_idx,
                          declared)
    quats, rates_read = read
    series = {}
    for inst, (t, q) in quats.items():
        if len(t) < 2:
            raise FlightFormatError(f"{source}: tracker {inst!r} has {len(t)} sample(s); "
                                    "need at least 2")
        from scipy.spatial.transform import Rotation
        rot = Rotation.from_quat(q)
        series[inst] = AttitudeSeries(inst, t, rot.inv() if invert else rot)
    rates = {inst: RateSeries(inst, t, w) for inst, (t, w) in rates_read.items() if len(t)}
    header.update(quat_order=qo, time_unit=tu, rate_unit=ru,
                  frame=FRAMES[1] if invert else FRAMES[0])
    return FlightData(header=header, trackers=series, rates=rates, gyros=list(gyros),
                      truth=header.get("truth"), source=source)


def _data_lines(body: list[str]):
    """``(offset, line)`` of the data rows: blank and comment lines skipped."""
    return [(off, line) for off, line in enumerate(body)
            if line.strip() and not line.lstrip().startswith("#")]


def _read_rows_fast(body, ncols, tcol, tscale, rscale, quat_idx, rate_idx, declared):
    """The data rows read as whole arrays: ``({tracker: (t, unit quaternions)},
    {instrument: (t, rates)})``, or ``None`` when some row breaks a rule (then
    :func:`_read_rows` reads line by line and names the first fault). Reading thousands of
    rows cell by cell in Python kept the interpreter busy for half a second, and every other
    Python thread (the GUI's) waited for it meanwhile; numpy's C reader takes a few ms."""
    rows = [line for _, line in _data_lines(body)]
    text = ",\n,".join(rows)
    low = text.lower()
    if '"' in text or "nan" in low or "inf" in low:
        return None  # quoted cells, nan/inf: named line by line (so are cells of spaces)
    # empty cells read as NaN: every row framed in commas, ",," -> ",nan," (twice: overlaps)
    text = f",{text},".replace(",,", ",nan,").replace(",,", ",nan,")
    try:
        vals = np.loadtxt(io.StringIO(text[1:-1].replace(",\n,", "\n")), delimiter=",",
                          comments=None, ndmin=2) if rows else np.empty((0, ncols))
    except ValueError:
        return None
    empty = np.isnan(vals)  # the only NaNs are the empty cells
    if vals.shape[1] != ncols or np.isinf(vals).any() or empty[:, tcol].any():
        return None
    t = vals[:, tcol] * tscale
    quats, rates = {}, {}
    for inst in declared:
        got = _complete(t, vals, empty, quat_idx[inst])
        if got is None:
            return None
        ti, q = got
        nq = np.linalg.norm(q, axis=1)
        if (np.abs(nq - 1.0) > UNIT_TOL).any():
            return None
        quats[inst] = (ti, q / nq[:, None])
    for inst, idx in rate_idx.items():
        got = _complete(t, vals, empty, idx)
        if got is None:
            return None
        rates[inst] = (got[0], got[1] * rscale)
    return quats, rates


def _complete(t, vals, empty, idx):
    """``(t, values)`` of the rows where columns ``idx`` are all given, or ``None`` when a row
    gives only some of them or the times do not increase."""
    e = empty[:, idx]
    given = ~e.all(axis=1)
    if (e.any(axis=1) & given).any():
        return None
    ti = t[given]
    if (np.diff(ti) <= 0).any():
        return None
    return ti, vals[given][:, idx]


def _read_rows(body, col_line, cols, tcol, tscale, rscale, quat_idx, rate_idx, declared):
    """:func:`_read_rows_fast`'s result read line by line with the ``csv`` module; raises
    :class:`FlightFormatError` naming the line (and column) of the first fault."""
    qdata: dict[str, list] = {k: [] for k in declared}
    wdata: dict[str, list] = {k: [] for k in rate_idx}
    for off, line in _data_lines(body):
        lineno = col_line + 1 + off
        row = next(csv.reader([line]))
        if len(row) != len(cols):
            raise FlightFormatError(f"line {lineno}: expected {len(cols)} fields, got {len(row)}")

        def num(i, _row=row, _lineno=lineno):
            cell = _row[i].strip()
            if cell == "":
                return None
            try:
                v = float(cell)
            except ValueError:
                raise FlightFormatError(f"line {_lineno}, column {cols[i]!r}: cannot read "
                                        f"{cell!r} as a number") from None
            if not math.isfinite(v):
                raise FlightFormatError(f"line {_lineno}, column {cols[i]!r}: not finite")
            return v

        t = num(tcol)
        if t is None:
            raise FlightFormatError(f"line {lineno}: empty time")
        t *= tscale
        for inst in declared:
            vals = [num(i) for i in quat_idx[inst]]
            if all(v is None for v in vals):
                continue
            if any(v is None for v in vals):
                raise FlightFormatError(f"line {lineno}: {inst} quaternion is incomplete")
            q = np.array(vals)
            nq = float(np.linalg.norm(q))
            if abs(nq - 1.0) > UNIT_TOL:
                raise FlightFormatError(f"line {lineno}: {inst} quaternion has norm {nq:.6g}, "
                                        f"not 1 (tolerance {UNIT_TOL:g})")
            if qdata[inst] and t <= qdata[inst][-1][0]:
                raise FlightFormatError(f"line {lineno}: {inst} time {t:g} s does not increase "
                                        f"(previous {qdata[inst][-1][0]:g} s)")
            qdata[inst].append((t, q / nq, lineno))
        for inst, idx in rate_idx.items():
            vals = [num(i) for i in idx]
            if all(v is None for v in vals):
                continue
            if any(v is None for v in vals):
                raise FlightFormatError(f"line {lineno}: {inst} rate vector is incomplete")
            if wdata[inst] and t <= wdata[inst][-1][0]:
                raise FlightFormatError(f"line {lineno}: {inst} time {t:g} s does not increase")
            wdata[inst].append((t, np.array(vals) * rscale))
    quats = {inst: (np.array([r[0] for r in rows]), np.array([r[1] for r in rows]))
             for inst, rows in qdata.items()}
    rates = {inst: (np.array([r[0] for r in rows]),
                    np.array([r[1] for r in rows]).reshape(-1, 3))
             for inst, rows in wdata.items()}
    return quats, rates


def read_flight_csv(path: str | pathlib.Path, **options) -> FlightData:
    """Read a flight CSV file (``csv`` module + numpy); see :func:`parse_flight_csv`."""
    p = pathlib.Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FlightFormatError(f"{p}: not UTF-8 text ({exc})") from None
    return parse_flight_csv(text, source=str(p), **options)


# --------------------------------------------------------------------------- alignment

@dataclass
class Aligned:
    t: np.ndarray  #: common time base (s)
    rots: dict[str, Rotation]
    reference: str
    rejected: dict[str, int]  #: samples of the base dropped because of each tracker's gaps
    outside: int  #: base samples outside the common time span
    max_gap: dict[str, float]
    segments: list[tuple[int, int]]  #: [start, stop) runs of contiguous base samples


def _default_gap(t: np.ndarray) -> float:
    return 2.5 * float(np.median(np.diff(t)))


def align(data: FlightData, reference: str | None = None,
          max_gap: float | None = None) -> Aligned:
    """Put every tracker on the reference tracker's time stamps inside the common time span,
    interpolating the others with SLERP; a base time whose bracketing samples of some tracker
    are more than ``max_gap`` seconds apart (default 2.5 x that tracker's median interval) is
    rejected, never bridged."""
    from scipy.spatial.transform import Slerp
    names = list(data.trackers)
    ref = reference or names[0]
    if ref not in data.trackers:
        raise FlightDataError(f"no tracker {ref!r} (have {names})")
    base = data.trackers[ref]
    lo = max(s.t[0] for s in data.trackers.values())
    hi = min(s.t[-1] for s in data.trackers.values())
    inside = (base.t >= lo) & (base.t <= hi)
    keep = inside.copy()
    gaps: dict[str, float] = {}
    rejected: dict[str, int] = {}
    for name in names:
        s = data.trackers[name]
        g = max_gap if max_gap is not None else _default_gap(s.t)
        gaps[name] = g
        if name == ref:
            rejected[name] = 0
            continue
        tb = np.clip(base.t, s.t[0], s.t[-1])
        i = np.clip(np.searchsorted(s.t, tb, side="right") - 1, 0, len(s.t) - 2)
        exact = np.isclose(s.t[i], tb, rtol=0, atol=1e-9) | \
            np.isclose(s.t[i + 1], tb, rtol=0, atol=1e-9)
        bad = inside & ~exact & ((s.t[i + 1] - s.t[i]) > g)
        rejected[name] = int(np.sum(bad & keep))
        keep &= ~bad
    t = base.t[keep]
    if len(t) < 3:
        raise FlightDataError(f"only {len(t)} common samples after alignment (span "
                              f"{lo:g}..{hi:g} s); check time stamps and --max-gap")
    rots = {}
    for name in names:
        s = data.trackers[name]
        rots[name] = s.rot[np.flatnonzero(keep)] if name == ref else Slerp(s.t, s.rot)(t)
    # contiguous runs of the base (its own gaps, or rejected samples, break a run)
    idx = np.flatnonzero(keep)
    dt_ref = float(np.median(np.diff(base.t)))
    brk = np.flatnonzero((np.diff(idx) > 1) | (np.diff(t) > gaps[ref]) |
                         (np.diff(t) > 1.5 * dt_ref)) + 1
    edges = [0, *brk.tolist(), len(t)]
    segments = [(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]
    return Aligned(t, rots, ref, rejected, int(np.sum(~inside)), gaps, segments)


# --------------------------------------------------------------------------- statistics

def autocorrelation(x: np.ndarray, segments: Sequence[tuple[int, int]] | None = None,
                    max_lag: int | None = None) -> np.ndarray:
    """Pooled sample autocorrelation rho_0..rho_max_lag of a series made of contiguous
    ``segments`` (lags never cross a segment boundary); the global mean is removed."""
    x = np.asarray(x, dtype=float)
    segs = segments or [(0, len(x))]
    xc = x - x.mean()
    n = len(x)
    max_lag = min(max_lag or n // 4, max(1, max(b - a for a, b in segs) - 1))
    acov = np.zeros(max_lag + 1)
    for a, b in segs:
        s = xc[a:b]
        m = len(s)
        if m < 2:
            acov[0] += float(s @ s)
            continue
        nfft = 1 << (2 * m - 1).bit_length()
        f = np.fft.rfft(s, nfft)
        ac = np.fft.irfft(f * np.conj(f), nfft)[: min(m, max_lag + 1)]
        acov[: len(ac)] += ac
    acov /= n
    if acov[0] <= 0:
        return np.r_[1.0, np.zeros(max_lag)]
    return acov / acov[0]


@dataclass(frozen=True)
class SampleSize:
    """What :func:`sample_size` found for one series."""

    n_eff: float  #: effective number of independent samples for the variance of the mean
    tau: float  #: integrated autocorrelation time, samples
    lag: int  #: last lag L summed
    dof: float  #: equivalent degrees of freedom of the variance estimate, ``N / (2L + 1)``

    @property
    def small_sample_factor(self) -> float:
        """Factor on the sigma for the uncertainty of the variance estimate itself:
        ``sqrt(nu / (nu - 2))`` (Student-t with ``nu`` = :attr:`dof`), 1 for long data.
        ``nu`` is floored at 2.5 (factor 2.24): below that the sigma is not reliable at all
        (:data:`MIN_DOF` warns)."""
        nu = max(self.dof, 2.5)
        return math.sqrt(nu / (nu - 2.0))


#: below this many equivalent degrees of freedom the output warns that the data are too short
MIN_DOF = 5.0


def sample_size(x: np.ndarray, segments: Sequence[tuple[int, int]] | None = None,
                max_lag: int | None = None) -> SampleSize:
    """The integrated autocorrelation time ``tau = 1 + 2 sum rho_k``, truncated by Geyer's
    initial positive sequence (pair sums rho_2m + rho_2m+1 taken while positive, made
    non-increasing), and the effective number of independent samples for the variance of the
    mean, ``Var(mean) = s^2 / N_eff``.

    ``N_eff = (N - (2L + 1)) / tau`` with L the last lag summed: the autocovariances of a series
    whose own mean was removed are each low by about Var(mean), which the ``2L + 1`` term puts
    back (negligible when tau << N, it matters for a few correlation times of data). Limited to
    ``[1, N]``. For AR(1) with coefficient rho and tau << N, ``N_eff ~ N (1 - rho)/(1 + rho)``.

    ``dof = N / (2L + 1)``: the estimate of Var(mean) is a sum of 2L + 1 sample
    autocovariances (a flat lag window), whose relative variance is ``2 (2L + 1) / N``
    (Priestley), i.e. it scatters like ``chi2_nu / nu`` with ``nu = N / (2L + 1)``. With a few
    correlation times of data nu is small (600 s of a 30 s Gauss-Markov error at 2 Hz:
    nu ~ 6) and a sigma taken at face value is too small for the error it describes
    (E[e^2 / s^2] = nu / (nu - 2)); :attr:`SampleSize.small_sample_factor` corrects that.
    """
    n = len(x)
    rho = autocorrelation(x, segments, max_lag)
    tau = -1.0
    prev = math.inf
    last = 0
    for m in range(0, (len(rho) - 1) // 2 + 1):
        if 2 * m + 1 >= len(rho):
            break
        g = rho[2 * m] + rho[2 * m + 1]
        if g <= 0:
            break
        g = min(g, prev)
        tau += 2 * g
        prev = g
        last = 2 * m + 1
    tau = max(tau, 1.0)
    usable = max(n - (2 * last + 1), 1)
    return SampleSize(float(min(max(usable / tau, 1.0), n)), float(tau), int(last),
                      float(n / (2 * last + 1)))


def effective_sample_size(x: np.ndarray, segments: Sequence[tuple[int, int]] | None = None,
                          max_lag: int | None = None) -> tuple[float, float]:
    """``(N_eff, tau)`` of :func:`sample_size`."""
    s = sample_size(x, segments, max_lag)
    return s.n_eff, s.tau


# --------------------------------------------------------------------------- estimates

@dataclass
class Estimate:
    """A transition ``M[dst <- src]`` from flight data, with covariance in dst axes, and the
    statistics of the samples behind it. :attr:`transition` is the value type."""

    src: str
    dst: str
    matrix: np.ndarray
    cov: np.ndarray  #: rad^2, of d with M_true = exp([d]x) @ M_hat
    n: int
    n_eff: np.ndarray  #: per axis of dst
    tau: np.ndarray
    residual_sigma: np.ndarray  #: rad, per axis, of one sample
    rejected: int = 0
    extras: dict = field(default_factory=dict)
    dof: np.ndarray | None = None  #: per axis, equivalent dof of the variance estimate
    factor: np.ndarray | None = None  #: per axis small-sample factor already in ``cov``

    @property
    def transition(self) -> Transition:
        """The estimate as a :class:`~staralign.core.transition.Transition`, covariance in
        ``dst`` axes (``axes == dst``)."""
        return Transition(self.src, self.dst, self.matrix, self.cov, self.dst,
                          {"n": self.n, "rejected": self.rejected})

    @property
    def sigma(self) -> np.ndarray:
        """Per-axis sigma (rad) in dst axes."""
        return self.transition.sigma(self.dst)

    @property
    def sigma_uncorrected(self) -> np.ndarray:
        """The sigma without the small-sample factor (residual sigma / sqrt(N_eff) for a
        tracker pair)."""
        return self.sigma / (1.0 if self.factor is None else self.factor)

    @property
    def naive_sigma(self) -> np.ndarray:
        """residual sigma / sqrt(N): what pretending the samples independent would give."""
        return self.residual_sigma / math.sqrt(self.n)

    def error_vs(self, truth: np.ndarray) -> np.ndarray:
        """Rotation vector d (rad, dst axes) with truth = exp([d]x) @ matrix."""
        return self.transition.error_to(truth, self.dst)

    def nees(self, truth: np.ndarray) -> float:
        return self.transition.nees(truth)


def _factors(stats: Sequence[SampleSize], small_sample: bool) -> np.ndarray:
    return np.array([st.small_sample_factor if small_sample else 1.0 for st in stats])


def _cov_from_residuals(res: np.ndarray, segments, small_sample: bool = True):
    """Covariance of the mean of residual rows ``res`` (N, 3) using per-axis N_eff (and the
    per-axis small-sample factor): ``(cov, n_eff, tau, sigma, dof, factor)``."""
    n = len(res)
    sig = res.std(axis=0, ddof=1) if n > 1 else np.zeros(3)
    stats = [sample_size(res[:, k], segments) for k in range(3)]
    n_eff = np.array([s.n_eff for s in stats])
    tau = np.array([s.tau for s in stats])
    f = _factors(stats, small_sample)
    c = np.cov(res.T, ddof=1)
    scale = np.outer(f, f) / np.sqrt(np.outer(n_eff, n_eff))
    return c * scale, n_eff, tau, sig, np.array([s.dof for s in stats]), f


def estimate_relative(aligned: Aligned, src: str, dst: str, iterations: int = 3,
                      small_sample: bool = True) -> Estimate:
    """``M[dst <- src] = M[dst <- in] @ M[src <- in].T`` averaged on SO(3) over the common
    samples (chordal mean, then Karcher refinement), with the covariance of the mean from the
    residuals and their per-axis effective sample size, times the small-sample factor of
    :class:`SampleSize` unless ``small_sample`` is false."""
    for k in (src, dst):
        if k not in aligned.rots:
            raise FlightDataError(f"no tracker {k!r} in the aligned data")
    from scipy.spatial.transform import Rotation
    d = aligned.rots[dst] * aligned.rots[src].inv()
    m = d.mean()
    for _ in range(iterations):
        res = (d * m.inv()).as_rotvec()  # d_i = exp([res]x) m  (dst axes)
        m = Rotation.from_rotvec(res.mean(axis=0)) * m
    res = (d * m.inv()).as_rotvec()
    cov, n_eff, tau, sig, dof, f = _cov_from_residuals(res, aligned.segments, small_sample)
    return Estimate(src, dst, m.as_matrix(), cov, len(res), n_eff, tau, sig,
                    rejected=sum(aligned.rejected.values()), dof=dof, factor=f)


def tracker_rates(series: AttitudeSeries, max_gap: float | None = None) -> RateSeries:
    """Angular rate in the tracker's internal frame from consecutive attitudes: with
    ``M = M[int <- inertial]``, ``dM/dt = -[w]x M``, so over a step
    ``w = -rotvec(M_k+1 @ M_k.T) / dt``, placed at the step's midpoint. Steps longer than
    ``max_gap`` are skipped."""
    g = max_gap if max_gap is not None else _default_gap(series.t)
    dt = np.diff(series.t)
    ok = dt <= g
    rel = series.rot[1:] * series.rot[:-1].inv()
    w = -rel.as_rotvec() / dt[:, None]
    tm = 0.5 * (series.t[1:] + series.t[:-1])
    return RateSeries(series.name, tm[ok], w[ok])


def _interp_rates(r: RateSeries, t: np.ndarray, max_gap: float):
    i = np.clip(np.searchsorted(r.t, t, side="right") - 1, 0, len(r.t) - 2)
    ok = (t >= r.t[0]) & (t <= r.t[-1]) & ((r.t[i + 1] - r.t[i]) <= max_gap)
    u = ((t - r.t[i]) / (r.t[i + 1] - r.t[i]))[:, None]
    return (1 - u) * r.w[i] + u * r.w[i + 1], ok


def link_gyro(data: FlightData, gyro: str, tracker: str, max_gap: float | None = None,
              estimate_bias: bool = True, small_sample: bool = True) -> Estimate:
    """``M[gyro <- int]`` from simultaneous angular-rate vectors: the gyro's rates (its frame)
    against the tracker's (its own rate columns, else differentiated attitudes), interpolated
    linearly to the tracker's rate times; Wahba's problem by ``Rotation.align_vectors``. With
    ``estimate_bias`` a constant gyro bias is removed by centring both vector sets
    (``w_g - mean = M (w_int - mean)``) and reported in ``extras['bias']`` (rad/s).
    Covariance from the linearised least squares with the residual scale, each axis inflated by
    its residual autocorrelation time (and the small-sample factor of :class:`SampleSize`)."""
    if gyro not in data.rates:
        raise FlightDataError(f"no rate columns for gyro {gyro!r}")
    if tracker not in data.trackers:
        raise FlightDataError(f"no tracker {tracker!r}")
    tr = data.rates.get(tracker) or tracker_rates(data.trackers[tracker], max_gap)
    gr = data.rates[gyro]
    gap = max_gap if max_gap is not None else _default_gap(gr.t)
    wg, ok = _interp_rates(gr, tr.t, gap)
    a, b = wg[ok], tr.w[ok]
    n = len(a)
    if n < 6:
        raise FlightDataError(f"only {n} simultaneous rate samples of {gyro} and {tracker}")
    ac, bc = (a - a.mean(0), b - b.mean(0)) if estimate_bias else (a, b)
    sv = np.linalg.svd(bc, compute_uv=False)
    if sv[1] < 1e-6 * max(sv[0], 1e-300):
        raise FlightDataError("the angular rate does not change direction: the rotation about "
                              "it is unobservable (manoeuvre about two axes at least)")
    from scipy.spatial.transform import Rotation
    rot, _ = Rotation.align_vectors(ac, bc)
    mat = rot.as_matrix()
    bias = a.mean(0) - mat @ b.mean(0) if estimate_bias else np.zeros(3)
    res = a - b @ mat.T - bias
    dof = 3 * n - (6 if estimate_bias else 3)
    s2 = float(np.sum(res ** 2) / dof)
    c = bc @ mat.T
    info = (np.sum(c * c) * np.eye(3) - c.T @ c) / s2
    cov = np.linalg.inv(info)
    segs = [(0, n)]
    stats = [sample_size(res[:, k], segs) for k in range(3)]
    tau = np.array([s.tau for s in stats])
    f = _factors(stats, small_sample)
    cov = cov * np.sqrt(np.outer(tau, tau)) * np.outer(f, f)
    n_eff = np.array([s.n_eff for s in stats])
    return Estimate(tracker, gyro, mat, cov, n, n_eff, tau, res.std(axis=0, ddof=1),
                    extras={"bias": bias, "rate_rms": float(np.sqrt(np.mean(np.sum(bc ** 2, 1)))),
                            "from": "rate columns" if tracker in data.rates
                            else "differentiated attitudes"},
                    dof=np.array([s.dof for s in stats]), factor=f)


# --------------------------------------------------------------------------- report

SIGMA_METHOD = (
    "Star-tracker errors are correlated in time, so the sigma of a mean is not the sample sigma "
    "/ sqrt(N). N_eff, the effective number of independent samples, is estimated from the data: "
    "per axis, from the autocorrelation of the residuals (integrated autocorrelation time tau, "
    "Geyer's initial positive sequence, lags up to L), N_eff = (N - 2L - 1) / tau. The sigma is "
    "the residual sigma / sqrt(N_eff)")
SMALL_SAMPLE_ON = (
    ", times a small-sample factor sqrt(nu / (nu - 2)), nu = N / (2L + 1), for the scatter of "
    "that estimate itself (it matters with a few tens of correlation times of data or less).")
SMALL_SAMPLE_OFF = (
    "; the small-sample factor sqrt(nu / (nu - 2)), nu = N / (2L + 1), is OFF, so with short "
    "data the sigma is optimistic.")
NAIVE_NOTE = " 'naive' = residual sigma / sqrt(N) is NOT a valid sigma."


def analyse(data: FlightData, max_gap: float | None = None,
            reference: str | None = None, small_sample: bool = True) -> dict:
    """Every tracker against the reference one, every gyro against the reference tracker,
    as a JSON-ready dict (arcsec at the edge). A simulated file's truth is not looked at
    (:func:`staralign.sim.flight.score` compares the result with it)."""
    al = align(data, reference, max_gap)
    ref = al.reference
    if len(data.trackers) < 2 and not data.gyros:
        raise FlightDataError(f"only one tracker ({ref}) and no gyro: nothing to link")
    out = {"source": data.source, "reference": ref, "n_common": len(al.t),
           "outside_common_span": al.outside, "rejected_for_gaps": al.rejected,
           "max_gap_s": al.max_gap, "segments": len(al.segments),
           "sigma_method": SIGMA_METHOD + (SMALL_SAMPLE_ON if small_sample else
                                           SMALL_SAMPLE_OFF) + NAIVE_NOTE,
           "small_sample_correction": bool(small_sample), "pairs": [], "gyros": []}
    for name in data.trackers:
        if name == ref:
            continue
        e = estimate_relative(al, ref, name, small_sample=small_sample)
        out["pairs"].append(_est_json(e, f"M[{name} <- {ref}]"))
    for g in data.gyros:
        try:
            e = link_gyro(data, g, ref, max_gap, small_sample=small_sample)
        except FlightDataError as exc:
            out["gyros"].append({"name": f"M[{g} <- {ref}]", "error": str(exc)})
            continue
        j = _est_json(e, f"M[{g} <- {ref}]")
        j["bias_arcsec_s"] = (e.extras["bias"] / ARCSEC).tolist()
        j["rates_from"] = e.extras["from"]
        j["rate_rms_deg_s"] = e.extras["rate_rms"] / DEG
        out["gyros"].append(j)
    return out


def _est_json(e: Estimate, name: str) -> dict:
    j = {"name": name, "matrix": e.matrix.tolist(), "cov_rad2": e.cov.tolist(),
         "sigma_arcsec": (e.sigma / ARCSEC).tolist(),
         "sigma_src_arcsec": (e.transition.sigma(e.src) / ARCSEC).tolist(),
         "n": e.n, "n_eff": e.n_eff.tolist(),
         "tau": e.tau.tolist(), "residual_sigma_arcsec": (e.residual_sigma / ARCSEC).tolist(),
         "naive_sigma_arcsec": (e.naive_sigma / ARCSEC).tolist(),
         "sigma_uncorrected_arcsec": (e.sigma_uncorrected / ARCSEC).tolist(),
         "dof": None if e.dof is None else e.dof.tolist(),
         "small_sample_factor": None if e.factor is None else e.factor.tolist()}
    if e.dof is not None and float(np.min(e.dof)) < MIN_DOF:
        j["warning"] = (f"short data: only {float(np.min(e.dof)):.1f} equivalent degrees of "
                        "freedom for the sigma; it is uncertain by about "
                        f"{100 / math.sqrt(2 * max(float(np.min(e.dof)), 1.0)):.0f} %. "
                        "Use more correlation times of data.")
    return j
