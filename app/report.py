"""Calibration report (PDF) of a stored session: what an engineer reads, checks and signs.

:func:`report_data` gathers everything from the store (Qt-free); :func:`render_pdf` draws it
with ``QPdfWriter`` + ``QPainter`` (works without a display: ``QT_QPA_PLATFORM=offscreen``).

Contents: stand, instruments and serial numbers (with verification due dates), operator and
dates; each transition with its matrix, rotation angles in DMS and sigmas (per axis and
direction/roll); the adjustment (chi-square, theodolite azimuths); loop and consistency checks;
the error budget's prediction next to the achieved sigma; the residual table and the crosshair
residual plot; signature lines.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from staralign.core.rotations import ARCSEC, direction_roll, format_dms, matrix_to_rotvec

# --------------------------------------------------------------------------- data (Qt-free)


@dataclass
class ReportData:
    session: dict
    equipment: list[dict]
    results: list[dict]
    solution: dict | None
    residual_rows: list[dict]
    star_points: list[dict]  # point, x_deg, y_deg (in the internal frame), residual dx, dy (")
    loop_checks: list[dict]
    budget: dict | None
    notes: list[str] = field(default_factory=list)


def _dms(rad: float) -> str:
    return format_dms(math.degrees(rad), decimals=1, signed=True)


def report_data(store, session_id) -> ReportData:
    from staralign.core import export

    sess = store.get_session(session_id)
    sid = sess.id
    sol, results = export.latest_results(store, sid)
    obs = {o.step: o for o in store.observations(sid)}
    notes: list[str] = []
    session = {"id": sid, "uuid": sess.uuid, "stand": sess.stand, "operator": sess.operator,
               "operation": sess.operation, "started": sess.started, "finished": sess.finished,
               "status": sess.effective_status, "recorded_with": sess.software_version,
               "observations": sess.n_observations, "planned": sess.planned_steps,
               "excluded": sess.n_excluded, "params": sess.params}
    day = (sess.finished or sess.started)[:10]
    equipment = []
    for i in store.instruments(sid):
        due = i.verification_due
        equipment.append({"role": i.role, "kind": i.kind.replace("_", " "), "model": i.model,
                          "serial": i.serial, "verification_due": due or "-",
                          "overdue": bool(due and due < day)})
    res = []
    for r in results:
        rec = export.result_record(r)
        m = np.asarray(rec["matrix"])
        rv = matrix_to_rotvec(m)
        sig = np.asarray(rec["sigma_arcsec"]) * ARCSEC
        dr = direction_roll(sig, 2)
        rec.update(angles_dms=[_dms(a) for a in rv],
                   angle_dms=format_dms(math.degrees(float(np.linalg.norm(rv))), 1),
                   sigma_text=" / ".join(f"{s / ARCSEC:.2f}\"" for s in sig),
                   dr_text=f"{dr.direction / ARCSEC:.2f}\" / {dr.roll / ARCSEC:.2f}\"")
        res.append(rec)
    solution = None
    rows: list[dict] = []
    stars: list[dict] = []
    if sol is not None:
        solution = {"id": sol.id, "created": sol.created, "solver": sol.solver,
                    "chi2": sol.chi2, "dof": sol.dof, **sol.summary}
        by_step: dict[int, dict] = {}
        for r in sol.residuals:
            d = by_step.setdefault(r["step"], {"step": r["step"], "type": r["type"],
                                               "theo": None, "tracker": None, "w": 0.0,
                                               "outlier": False})
            d["theo" if r["part"] == "theodolite" else "tracker"] = r["arcsec"]
            d["w"] = max(d["w"], max(abs(x) for x in r["normalised"]))
            d["outlier"] = d["outlier"] or r["outlier"]
        for step in sorted(by_step):
            d = by_step[step]
            o = obs[step].data if step in obs else {}
            if d["type"] == "sighting":
                what = f"-> {o.get('target', '?')}"
            elif d["type"] == "autocollimation":
                what = f"{o.get('frame', '?')} {o.get('face', '')}"
            else:
                what = f"{o.get('instrument', '?')} point {o.get('point', '?')}"
            d.update(theodolite=o.get("theodolite", "?"), what=what,
                     hz=o.get("hz_deg"), v=o.get("v_deg"))
            rows.append(d)
            if d["type"] == "star" and "vector" in o:
                u = np.asarray(o["vector"], float)
                stars.append({"point": o.get("point"), "x_deg": math.degrees(u[0] / u[2]),
                              "y_deg": math.degrees(u[1] / u[2]),
                              "tracker": d["tracker"], "theo": d["theo"]})
    loops = _loop_checks(res, solution)
    budget = _budget(store, sess, res, notes)
    return ReportData(session, equipment, res, solution, rows, stars, loops, budget, notes)


def _loop_checks(results: list[dict], solution: dict | None) -> list[dict]:
    out = []
    if solution:
        for vc in solution.get("vertical_checks", []):
            out.append({"name": f"mutual sighting {vc['a']} <-> {vc['b']}: V_A + V_B - 180 deg",
                        "value": f"{vc['misclosure_arcsec']:+.2f}\"",
                        "detail": f"{vc['n_ab']} + {vc['n_ba']} readings"})
    by = {(r["src"], r["dst"]): np.asarray(r["matrix"]) for r in results}
    for (a, b), m_ab in by.items():
        for (b2, c), m_bc in by.items():
            if b2 != b or (a, c) not in by:
                continue
            loop = by[(a, c)].T @ m_bc @ m_ab
            ang = float(np.linalg.norm(matrix_to_rotvec(loop))) / ARCSEC
            out.append({"name": f"loop {a} -> {b} -> {c} -> {a}",
                        "value": f"{ang:.3f}\"",
                        "detail": "one adjustment: closes by construction"})
    out.append({"name": "op 3 vs op 4: M[mount <- int] by two paths", "value": "n/a",
                "detail": "needs op 1, M[cubeK <- mount]"})
    return out


def _budget(store, sess, results: list[dict], notes: list[str]) -> dict | None:
    """Prediction of the paper's rules for M[cube <- int] next to the achieved sigma."""
    op2a = next((r for r in results if r["operation"] == "stage1.op2a"), None)
    setup = sess.setup or {}
    if op2a is None:
        return None
    inst = next((i for i in setup.get("instruments", []) if i.get("frame") == op2a["src"]),
                None)
    theos = setup.get("theodolites", [])
    if inst is None or not theos:
        return None
    n = sum(1 for o in store.observations(sess.id, include_excluded=False)
            if o.type == "star" and o.data.get("instrument") == inst["id"])
    sigma_star = float(inst.get("sigma_arcsec", 1.0))
    sigma_theod = float(np.mean([t.get("sigma_arcsec", 3.0) for t in theos]))
    fov = math.radians(float(inst.get("fov_deg") or 20.0))
    try:
        from staralign.core.budget import internal_frame_sigma

        s = internal_frame_sigma(sigma_star, sigma_theod, n, fov)
        xy, z = s.xy, s.z
        source = "staralign.core.budget.internal_frame_sigma (paper Table 5, note **)"
    except ImportError:
        xy = math.sqrt(sigma_star ** 2 + sigma_theod ** 2) / math.sqrt(n)
        z = xy * 2.0 / fov
        source = "computed here: sigma_XY = sqrt(s_star^2 + s_theod^2)/sqrt(n), sigma_Z = 2/phi"
        notes.append("budget module not available: internal-frame rule computed in the report")
    six = sigma_theod * math.sqrt(6.0)  # Table 5: transition by six measurements, n = 6
    return {"n": n, "sigma_star": sigma_star, "sigma_theod": sigma_theod,
            "fov_deg": math.degrees(fov), "internal": (xy, z), "six": six,
            "total": (math.hypot(xy, six), math.hypot(z, six)),
            "achieved": (op2a["sigma_direction_arcsec"], op2a["sigma_roll_arcsec"]),
            "source": source, "name": op2a["name"]}


# --------------------------------------------------------------------------- PDF rendering

def _app():
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from PySide6.QtGui import QGuiApplication

    return QGuiApplication.instance() or QGuiApplication([])


class _Doc:
    """A minimal flowing layout on QPdfWriter pages, in millimetres."""

    MARGIN = 16.0

    def __init__(self, path: str, title: str, footer: str):
        from PySide6.QtCore import QMarginsF
        from PySide6.QtGui import QPageLayout, QPageSize, QPainter, QPdfWriter

        self.w = QPdfWriter(path)
        self.w.setTitle(title)
        self.w.setCreator("StarAlign")
        self.w.setResolution(300)
        self.w.setPageLayout(QPageLayout(QPageSize(QPageSize.PageSizeId.A4),
                                         QPageLayout.Orientation.Portrait,
                                         QMarginsF(0, 0, 0, 0)))
        self.p = QPainter(self.w)
        self.k = 300 / 25.4  # device units per mm
        self.page_w, self.page_h = 210.0, 297.0
        self.y = self.MARGIN
        self.page = 1
        self.footer = footer
        self._footer()

    # -- units and fonts
    def u(self, mm: float) -> float:
        return mm * self.k

    def font(self, size: float = 9.0, bold: bool = False, mono: bool = False):
        from PySide6.QtGui import QFont

        f = QFont("DejaVu Sans Mono" if mono else "DejaVu Sans")
        f.setPointSizeF(size)
        f.setBold(bold)
        self.p.setFont(f)
        return f

    def line_h(self, size: float) -> float:
        return size * 0.3528 * 1.45  # pt to mm, with leading

    # -- flow
    def need(self, mm: float) -> None:
        if self.y + mm > self.page_h - self.MARGIN - 8:
            self.new_page()

    def new_page(self) -> None:
        self.w.newPage()
        self.page += 1
        self.y = self.MARGIN
        self._footer()

    def _footer(self) -> None:
        from PySide6.QtCore import QPointF

        self.font(7)
        self.p.drawText(QPointF(self.u(self.MARGIN), self.u(self.page_h - 9)), self.footer)
        txt = f"page {self.page}"
        fm = self.p.fontMetrics()
        self.p.drawText(QPointF(self.u(self.page_w - self.MARGIN) - fm.horizontalAdvance(txt),
                                self.u(self.page_h - 9)), txt)
        self.p.drawLine(QPointF(self.u(self.MARGIN), self.u(self.page_h - 12)),
                        QPointF(self.u(self.page_w - self.MARGIN), self.u(self.page_h - 12)))

    def text(self, s: str, size: float = 9.0, bold: bool = False, mono: bool = False,
             x: float | None = None, advance: bool = True) -> None:
        from PySide6.QtCore import QPointF

        h = self.line_h(size)
        self.need(h)
        self.font(size, bold, mono)
        self.p.drawText(QPointF(self.u(self.MARGIN if x is None else x),
                                self.u(self.y + h * 0.75)), s)
        if advance:
            self.y += h

    def para(self, s: str, size: float = 8.5) -> None:
        """Word-wrapped paragraph over the text width."""
        self.font(size)
        fm = self.p.fontMetrics()
        width = self.u(self.page_w - 2 * self.MARGIN)
        line = ""
        for word in s.split():
            trial = f"{line} {word}".strip()
            if fm.horizontalAdvance(trial) > width and line:
                self.text(line, size)
                line = word
            else:
                line = trial
        if line:
            self.text(line, size)

    def heading(self, s: str) -> None:
        self.y += 2.5
        self.need(32)  # never leave a heading alone at the foot of a page
        self.text(s, 11.5, bold=True)
        from PySide6.QtCore import QPointF

        self.p.drawLine(QPointF(self.u(self.MARGIN), self.u(self.y)),
                        QPointF(self.u(self.page_w - self.MARGIN), self.u(self.y)))
        self.y += 1.5

    def table(self, header: list[str] | None, rows: list[list[str]], widths: list[float],
              size: float = 8.0, mono_cols: tuple[int, ...] = (), bold_rows=(),
              align_right: tuple[int, ...] = ()) -> None:
        from PySide6.QtCore import QPointF

        h = self.line_h(size)
        if len(rows) <= 12:  # keep a small table on one page
            self.need(h * (len(rows) + 1) + 1)

        def draw_row(cells, bold, mono_all=False):
            self.need(h)
            x = self.MARGIN
            for i, (c, wmm) in enumerate(zip(cells, widths, strict=False)):
                self.font(size, bold, mono_all or i in mono_cols)
                fm = self.p.fontMetrics()
                s = str(c)
                while s and fm.horizontalAdvance(s) > self.u(wmm - 1.0):
                    s = s[:-1]
                dx = 0.0
                if i in align_right:
                    dx = self.u(wmm - 1.5) - fm.horizontalAdvance(s)
                self.p.drawText(QPointF(self.u(x) + dx, self.u(self.y + h * 0.75)), s)
                x += wmm
            self.y += h

        def draw_header():
            if header is None:
                return
            draw_row(header, True)
            self.p.drawLine(QPointF(self.u(self.MARGIN), self.u(self.y)),
                            QPointF(self.u(self.MARGIN + sum(widths)), self.u(self.y)))
            self.y += 0.6

        draw_header()
        for k, r in enumerate(rows):
            if self.y + h > self.page_h - self.MARGIN - 8:
                self.new_page()
                draw_header()
            draw_row(r, k in bold_rows)

    def finish(self) -> int:
        self.p.end()
        return self.page


def _residual_plot(doc: _Doc, stars: list[dict], size_mm: float = 120.0) -> None:
    """Crosshair nodes on the detector (internal frame, degrees) with the star tracker's
    residual arrows (dx, dy), scaled so the largest is ~12 mm."""
    from PySide6.QtCore import QPointF, QRectF, Qt
    from PySide6.QtGui import QColor, QPen

    p = doc.p
    doc.need(size_mm + 14)
    x0 = doc.MARGIN + (doc.page_w - 2 * doc.MARGIN - size_mm) / 2
    y0 = doc.y
    box = QRectF(doc.u(x0), doc.u(y0), doc.u(size_mm), doc.u(size_mm))
    extent = max([abs(s["x_deg"]) for s in stars] + [abs(s["y_deg"]) for s in stars] + [1.0])
    extent = math.ceil(extent + 0.5)

    def to_px(xd, yd):
        cx = x0 + size_mm / 2 + xd / extent * size_mm / 2
        cy = y0 + size_mm / 2 - yd / extent * size_mm / 2
        return QPointF(doc.u(cx), doc.u(cy))

    p.setPen(QPen(QColor(0, 0, 0), doc.u(0.25)))
    p.drawRect(box)
    grid = QPen(QColor(200, 200, 200), doc.u(0.15))
    doc.font(6.5)
    for g in range(-extent, extent + 1):
        p.setPen(grid)
        p.drawLine(to_px(g, -extent), to_px(g, extent))
        p.drawLine(to_px(-extent, g), to_px(extent, g))
        p.setPen(QPen(QColor(0, 0, 0)))
        if g % max(1, extent // 4) == 0:
            a = to_px(g, -extent)
            p.drawText(QPointF(a.x() - doc.u(1.5), a.y() + doc.u(3.5)), f"{g}°")
            b = to_px(-extent, g)
            p.drawText(QPointF(b.x() - doc.u(6), b.y() + doc.u(1)), f"{g}°")
    mags = [math.hypot(*s["tracker"]) for s in stars if s["tracker"]]
    vmax = max(mags + [1e-9])
    scale_mm = 12.0 / vmax  # mm per arcsec
    nice = [0.5, 1, 2, 5, 10, 20, 50, 100]
    bar = next((v for v in nice if v >= vmax / 2), nice[-1])
    for s in stars:
        c = to_px(s["x_deg"], s["y_deg"])
        p.setPen(QPen(QColor(0, 0, 0), doc.u(0.2)))
        p.setBrush(QColor(0, 0, 0))
        p.drawEllipse(c, doc.u(0.7), doc.u(0.7))
        # the tracker's residual, in the detector axes (the theodolite's part of the same
        # misfit is in the residual table, in its own axes)
        for part, color, width in (("tracker", QColor(215, 40, 40), 0.5),):
            r = s[part]
            if not r:
                continue
            p.setPen(QPen(color, doc.u(width)))
            dx, dy = doc.u(r[0] * scale_mm), -doc.u(r[1] * scale_mm)
            end = QPointF(c.x() + dx, c.y() + dy)
            p.drawLine(c, end)
            ln = math.hypot(dx, dy)
            if ln > doc.u(1.2):  # arrowhead
                ux, uy = dx / ln, dy / ln
                a = doc.u(1.0 + width)
                for sgn in (1, -1):
                    p.drawLine(end, QPointF(end.x() - a * (ux * 0.87 - sgn * uy * 0.5),
                                            end.y() - a * (uy * 0.87 + sgn * ux * 0.5)))
        p.setPen(QPen(QColor(0, 0, 0)))
        doc.font(5.5)
        p.drawText(QPointF(c.x() + doc.u(1.0), c.y() + doc.u(2.6)), str(s["point"]))
    p.setBrush(Qt.BrushStyle.NoBrush)
    # legend and scale bar
    ly = y0 + size_mm + 10
    p.setPen(QPen(QColor(215, 40, 40), doc.u(0.9)))
    p.drawLine(QPointF(doc.u(x0), doc.u(ly)), QPointF(doc.u(x0 + 6), doc.u(ly)))
    p.setPen(QPen(QColor(0, 0, 0)))
    doc.font(7)
    p.drawText(QPointF(doc.u(x0 + 7.5), doc.u(ly + 1.0)),
               "star tracker residual (dx, dy), measured minus adjusted")
    p.setPen(QPen(QColor(0, 0, 0), doc.u(0.5)))
    bx = x0 + size_mm - bar * scale_mm
    p.drawLine(QPointF(doc.u(bx), doc.u(ly)), QPointF(doc.u(x0 + size_mm), doc.u(ly)))
    for xe in (bx, x0 + size_mm):
        p.drawLine(QPointF(doc.u(xe), doc.u(ly - 1)), QPointF(doc.u(xe), doc.u(ly + 1)))
    fm = p.fontMetrics()
    label = f"scale {bar:g}\""
    p.drawText(QPointF(doc.u(bx - 2) - fm.horizontalAdvance(label), doc.u(ly + 1.0)), label)
    doc.y = ly + 4


def render_pdf(data: ReportData, out: str | Path) -> int:
    """Write the report; returns the number of pages."""
    _app()
    s = data.session
    from staralign import __version__

    title = f"StarAlign calibration report - session {s['id']}"
    doc = _Doc(str(out), title, f"StarAlign {__version__} - session {s['id']} ({s['uuid']})")
    doc.text("Calibration report", 17, bold=True)
    doc.text(f"Stage I, {s['operation']}: transition from the internal frame to the "
             "instrument cube frame, M[cube <- int]", 9.5)
    doc.y += 2
    info = [["Stand", s["stand"]], ["Operator", s["operator"]],
            ["Session", f"{s['id']}  ({s['uuid']})"],
            ["Started", s["started"]], ["Finished", s["finished"] or "not finished"],
            ["Status", f"{s['status']}, {s['observations']} of {s['planned']} planned "
                       f"observations stored, {s['excluded']} excluded"],
            ["Recorded with", s["recorded_with"]]]
    if s["params"].get("simulated"):
        info.append(["Source", f"virtual stand (simulation), seed {s['params'].get('seed')}"])
    doc.table(None, info, [34, 144], size=8.5)

    doc.heading("Instruments")
    doc.table(["role", "kind", "model", "serial number", "verification due"],
              [[e["role"], e["kind"], e["model"], e["serial"],
                e["verification_due"] + ("  OVERDUE" if e["overdue"] else "")]
               for e in data.equipment], [18, 28, 58, 36, 38])

    doc.heading("Results")
    doc.para("Convention: M[dst <- src] maps coordinates in src to dst (v_dst = M v_src); its "
             "rows are the dst axes in src. Angles: rotation vector of M about the src axes "
             "x, y, z. Sigmas (1-sigma) of the small rotation error in src axes; "
             "direction / roll about the src z axis (the boresight for an internal frame).")
    if not data.results:
        doc.text("No results stored for this session (not solved).", 9, bold=True)
    for r in data.results:
        doc.need(40)
        doc.y += 1.5
        doc.text(f"{r['name']}    ({r['operation']})", 9.5, bold=True)
        m = np.asarray(r["matrix"])
        for row in m:
            doc.text("    [" + "  ".join(f"{x: .10f}" for x in row) + " ]", 8.5, mono=True)
        doc.text("rotation about x, y, z:  " + "   ".join(r["angles_dms"])
                 + f"     (angle {r['angle_dms']})", 8.5)
        doc.text(f"sigma x / y / z:  {r['sigma_text']}      direction / roll:  {r['dr_text']}",
                 8.5)
        q = r["quaternion_wxyz"]
        doc.text("quaternion (w, x, y, z):  " + "  ".join(f"{x:.12f}" for x in q), 8.0,
                 mono=True)

    sol = data.solution
    if sol:
        doc.heading("Adjustment")
        p_val = sol.get("p_value")
        doc.text(f"solver {sol['solver']}, solution {sol['id']} of {sol['created']}", 8.5)
        doc.text(f"chi-square {sol['chi2']:.2f} with {sol['dof']} degrees of freedom "
                 f"(chi2/dof {sol['chi2'] / max(sol['dof'], 1):.2f}"
                 + (f", p = {p_val:.3f}" if p_val is not None else "") + f"); "
                 f"{sol.get('n_outliers', 0)} outliers (|w| > 3.5); "
                 f"{len(sol.get('observations', []))} observations used", 8.5)
        az = sol.get("azimuth_deg", {})
        azs = sol.get("azimuth_sigma_arcsec", {})
        doc.text("theodolite azimuths:  " + ";  ".join(
            f"{t} {format_dms(a, 1)} +/- {azs.get(t, 0):.2f}\"" for t, a in az.items()), 8.5)
        for w in sol.get("warnings", []):
            doc.text(f"warning: {w}", 8.5)

    doc.heading("Loop and consistency checks")
    doc.table(["check", "misclosure", "note"],
              [[c["name"], c["value"], c["detail"]] for c in data.loop_checks],
              [92, 24, 62], size=7.8, align_right=(1,))

    b = data.budget
    doc.heading("Error budget: prediction and achieved")
    if b is None:
        doc.text("no M[cube <- int] result: nothing to compare", 8.5)
    else:
        doc.para(f"{b['name']}: internal frame realised by n = {b['n']} star points "
                 f"(sigma_star = {b['sigma_star']:g}\", sigma_theod = {b['sigma_theod']:g}\", "
                 f"field of view phi = {b['fov_deg']:g} deg), rule from {b['source']}; "
                 f"transition by six measurements sigma_theod * sqrt(6) (Table 5).")
        ix, iz = b["internal"]
        tx, tz = b["total"]
        ax, az_ = b["achieved"]
        doc.table(["", "direction", "roll"],
                  [["internal frame realised (paper rule)", f"{ix:.2f}\"", f"{iz:.2f}\""],
                   ["transition by six measurements", f"{b['six']:.2f}\"", f"{b['six']:.2f}\""],
                   ["predicted M[cube <- int] (root sum square)", f"{tx:.2f}\"", f"{tz:.2f}\""],
                   ["paper Table 4, M[cube <- int]", "8\" to 9\"", "10\" to 36\""],
                   ["achieved (this adjustment, a-priori sigmas)", f"{ax:.2f}\"", f"{az_:.2f}\""]],
                  [100, 30, 30], size=8.2, bold_rows=(4,), align_right=(1, 2))
        doc.para("The paper's rule sigma_Z = sigma_XY * 2/phi assumes star points spread over "
                 "the whole field of view; a crosshair of 1 degree steps spans a smaller "
                 "part of it, so its achieved roll sigma is larger than the rule predicts.",
                 8.0)
    for n in data.notes:
        doc.para(f"Note: {n}", 8.0)

    if data.star_points:
        doc.heading("Crosshair residuals")
        doc.para("Star points in the star tracker's internal frame (x = X/Z, y = Y/Z in "
                 "degrees) with the residuals of the adjustment (measured minus adjusted).", 8.0)
        doc.y += 4
        _residual_plot(doc, data.star_points)

    if data.residual_rows:
        doc.heading("Residuals of every observation (arcsec)")
        rows = []
        for d in data.residual_rows:
            th = d["theo"] or ("", "")
            tr = d["tracker"] or ("", "")
            f = (lambda x: f"{x:+.2f}" if x != "" else "")  # noqa: E731
            rows.append([str(d["step"]), d["type"], d["theodolite"], d["what"],
                         f"{d['hz']:.6f}" if d["hz"] is not None else "",
                         f"{d['v']:.6f}" if d["v"] is not None else "",
                         f(th[0]), f(th[1]), f(tr[0]), f(tr[1]), f"{d['w']:.2f}",
                         "OUTLIER" if d["outlier"] else ""])
        doc.table(["step", "type", "theod.", "target", "Hz (deg)", "V (deg)", "dHz sinV",
                   "dV", "tr dx", "tr dy", "|w|max", ""], rows,
                  [9, 24, 11, 30, 18, 16, 13, 11, 11, 11, 11, 13], size=6.8,
                  mono_cols=(4, 5, 6, 7, 8, 9, 10), align_right=(0, 4, 5, 6, 7, 8, 9, 10))

    doc.heading("Signatures")
    doc.para("I confirm that the measurements were taken as recorded and that the results "
             "above follow from them.", 8.5)
    doc.need(45)
    doc.y += 4
    from PySide6.QtCore import QPointF

    for role, name in (("Measured by", s["operator"]), ("Checked by", ""), ("Approved by", "")):
        doc.need(14)
        doc.text(f"{role}:", 9, bold=True, advance=False)
        doc.text(name, 9, x=doc.MARGIN + 30, advance=False)
        y = doc.y + 5
        for x1, x2, label in ((doc.MARGIN + 70, doc.MARGIN + 130, "signature"),
                              (doc.MARGIN + 140, doc.MARGIN + 178, "date")):
            doc.p.drawLine(QPointF(doc.u(x1), doc.u(y)), QPointF(doc.u(x2), doc.u(y)))
            doc.font(6.5)
            doc.p.drawText(QPointF(doc.u(x1), doc.u(y + 3)), label)
        doc.y += 14
    return doc.finish()


def write_report(store, session_id, out: str | Path) -> int:
    return render_pdf(report_data(store, session_id), out)
