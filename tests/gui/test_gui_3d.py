"""The stand's 3D view during a live scan (issue 16's 3D bullet, issue 17's GUI lateness).

Screens at 1600x1000 and 1366x768 go to tests/artifacts/ (``gui_3d_*``).
"""
from __future__ import annotations

import argparse
import threading

import numpy as np
import pytest
from PySide6.QtCore import QObject


def _args(tmp_path, **kw):
    return argparse.Namespace(seed=kw.get("seed", 5), db=str(tmp_path / "s.sqlite"),
                              settings=str(tmp_path / "settings.ini"), lang=None,
                              delay=kw.get("delay", 0.05), demo=True, stand=None)


@pytest.fixture(params=[(1600, 1000), (1366, 768)], ids=["1600x1000", "1366x768"])
def scan_window(request, qtbot, tmp_path):
    from staralign.app.gui.app import build_window
    w = build_window(_args(tmp_path))
    qtbot.addWidget(w)
    w.resize(*request.param)
    w.show()
    qtbot.waitExposed(w)
    qtbot.waitUntil(lambda: w.ready, timeout=30000)
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.backend.is_connected(d.id) for d in w.backend.devices()),
                    timeout=10000)
    w.size_name = "x".join(map(str, request.param))
    yield w
    w.close()


def _display_xy(view, pts):
    """Display coordinates by the VTK renderer's own world-to-display transform (the camera
    of the picture just rendered)."""
    ren = view.plotter.renderer
    out = []
    for p in pts:
        ren.SetWorldPoint(*map(float, p), 1.0)
        ren.WorldToDisplay()
        out.append(ren.GetDisplayPoint()[:2])
    return np.asarray(out)


def _bbox_fraction(view, pts):
    vw, vh = view.plotter.renderer.GetSize()
    xy = _display_xy(view, pts)
    lo = np.clip(xy.min(axis=0), 0, (vw, vh))
    hi = np.clip(xy.max(axis=0), 0, (vw, vh))
    return float(np.prod(hi - lo) / (vw * vh)), (hi - lo) / (vw, vh)


def _actor_world_corners(actor):
    b = actor.GetBounds()          # with the user matrix: where it is drawn
    return np.array([(x, y, z) for x in b[0:2] for y in b[2:4] for z in b[4:6]])


def _lab(hex_color):
    """CIELAB (D65) of an sRGB colour: an independent perceptual distance."""
    h = hex_color.lstrip("#")
    c = np.array([int(h[i:i + 2], 16) / 255 for i in (0, 2, 4)])
    c = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ c / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def _hex(rgb):
    return "#" + "".join(f"{round(c * 255):02x}" for c in rgb)


def test_camera_frames_the_reading_and_legend(qtbot, scan_window, artifacts_dir):
    """During the star points the tracker and its cube fill a good part of the view (they
    covered ~3% when the whole stand was framed); an autocollimation frames the theodolite and
    the cube; every colour drawn is in the legend; triads are labelled X/Y/Z in red, green,
    blue and the star colours are far from those; the residuals are arrows on the detector
    with a scale bar whose length is what it says."""
    from staralign.app.gui import view3d as v3
    w = scan_window
    v = w.view3d
    # before the scan: the whole stand
    v.render_now()
    before, _ = _bbox_fraction(v, np.vstack([_actor_world_corners(v._actors[n][1])
                                            for n in ("tracker", "cube")]))
    xy = _display_xy(v, np.array(list(v.stand_points().values())))
    vw, vh = v.plotter.renderer.GetSize()
    assert (xy >= 0).all() and (xy[:, 0] <= vw).all() and (xy[:, 1] <= vh).all()
    w.grab().save(str(artifacts_dir / f"gui_3d_before_{w.size_name}.png"))
    seen = {}

    def watch():
        s = v.step
        if s is not None and s.kind not in seen and w.session is not None:
            if s.kind == "star" and len(v.stars) < 4:
                return False
            v.render_now()
            pts = np.vstack([_actor_world_corners(v._actors[n][1]) for n in ("tracker", "cube")])
            area, span = _bbox_fraction(v, pts)
            seen[s.kind] = (s, area, span, _display_xy(v, np.array(list(
                v.focus_points().values()))), v.plotter.renderer.GetSize())
            w.grab().save(str(artifacts_dir / f"gui_3d_{s.kind}_{w.size_name}.png"))
        return len(seen) == 3

    finished = []
    w.scan_finished.connect(finished.append)
    w.start_scan(14)
    qtbot.waitUntil(lambda: watch() or bool(finished), timeout=60000)
    qtbot.waitUntil(lambda: bool(finished), timeout=60000)
    last = v.step
    assert last.kind == "star"                 # set by the main window as the scan ran
    watch()
    for kind in ("sighting", "autocollimation"):
        if kind not in seen:                   # the 5 Hz refresh missed these few steps
            v.set_step(next(st for st in w.session.steps if st.kind == kind))
            watch()
    v.set_step(last)
    s, area, span, _, _ = seen["star"]
    assert area > 0.08 and span.max() > 0.35, (area, span, before)
    assert area > 4 * before, (area, before)
    for kind in ("autocollimation", "sighting"):
        s, _, _, xy, (vw, vh) = seen[kind]
        assert (xy >= -1).all() and (xy[:, 0] <= vw + 1).all() and (xy[:, 1] <= vh + 1).all()
        assert (xy.max(axis=0) - xy.min(axis=0)).max() / max(vw, vh) > 0.3
    assert s.device in v.focus_points(s)
    v.render_now()
    w.grab().save(str(artifacts_dir / f"gui_3d_after_{w.size_name}.png"))
    v.grab().save(str(artifacts_dir / f"gui_3d_view_{w.size_name}.png"))

    # every colour drawn is in the legend, and the legend lists nothing that is not drawn
    legend = {c.lower() for c, _ in v.legend_entries()}
    drawn = {_hex(v._actors[n][1].GetProperty().GetColor()) for n in v._actors
             if v._actors[n][1].GetVisibility()}
    assert drawn <= legend, drawn - legend
    for c, text in v.legend_entries():
        assert c in v.legend.text() and text in v.legend.text()
    # measurements are far from the axis colours (CIELAB distance), and the axes are RGB
    assert [tuple(int(c[i:i + 2], 16) > 150 for i in (1, 3, 5)) for c in v3.AXIS_COLORS] == \
        [(True, False, False), (False, True, False), (False, False, True)]
    for c in (v3.MEASURED_COLOR, v3.PREDICTED_COLOR, v3.RESIDUAL_COLOR, v3.BEAM_COLOR,
              v3.SIGHT_COLOR):
        d = min(np.linalg.norm(_lab(c) - _lab(a)) for a in v3.AXIS_COLORS)
        assert d > 25, (c, d)
    # triads labelled X/Y/Z in their axis colours, next to the axis tips
    for frame in ("int-axes", "cube-axes", "bracket-axes"):
        for i, name in enumerate("XYZ"):
            t = v._texts[f"{frame}-{i}"]
            assert t.GetInput() == name
            assert _hex(t.GetTextProperty().GetColor()) == v3.AXIS_COLORS[i]
            seg = v._last_pts[f"{frame}-{i}"]
            tip = seg[1]
            pos = np.array(t.GetPositionCoordinate().GetValue())
            assert np.linalg.norm(pos - tip) < 0.05
    # every theodolite and object labelled
    for tid in v.stand["theodolites"]:
        assert v._texts[f"{tid}-label"].GetInput().startswith(tid)
    for name in ("tracker-label", "cube-label", "bracket-label", "detector-label"):
        assert v._texts[name].GetInput()
    # residual arrows: a shaft and two head strokes per star, from the predicted position,
    # as long as the residual times the exaggeration on the detector's scale
    stars = [sp for sp in v.stars if sp.predicted is not None]
    resid = v._last_pts["resid"].reshape(-1, 2, 3)
    shafts = resid[0::3]
    assert len(shafts) == len(stars) == 14
    c, u, wv, mpd = v.detector()
    gain = v.exaggeration * v3.RESIDUAL_GAIN
    for sp, shaft in zip(stars, shafts, strict=True):
        px, py = v3.fov_coords(sp.predicted)
        mx, my = v3.fov_coords(sp.measured)
        start = shaft[0] - c
        assert (start @ u) / mpd == pytest.approx(px, abs=1e-6)
        assert (start @ wv) / mpd == pytest.approx(py, abs=1e-6)
        vec = shaft[1] - shaft[0]
        assert np.linalg.norm(vec) / mpd / gain * 3600 == pytest.approx(
            np.hypot(mx - px, my - py) * 3600, rel=1e-6)
    # the scale bar: its length is the number of arcseconds it is labelled with
    arcsec, length = v.residual_scale()
    bar = v._last_pts["scale"][:2]
    assert np.linalg.norm(bar[1] - bar[0]) == pytest.approx(length)
    assert length / mpd / gain * 3600 == pytest.approx(arcsec)
    assert v._texts["scale-label"].GetInput() == f'{arcsec:g}"'
    assert f"scale bar: {arcsec:g} arcsec" in v.legend.text()
    # the exaggeration explained, and the bar follows it
    v.set_exaggeration(1000)
    assert v.residual_scale()[0] < arcsec
    assert "residuals" in v.slider.toolTip()


def test_render_thread_bounded_rate(qtbot, tmp_path):
    """Rendering is off the GUI thread, on a timer, at most MAX_FPS a second and only when
    something changed: 200 state updates in a burst give a handful of renders, none while
    nothing changes; the GUI thread never waits for one."""
    from PySide6.QtWidgets import QApplication
    from staralign.app.gui import view3d as v3
    from staralign.app.gui.backend import Backend
    be = Backend(demo=True, seed=3)
    v = v3.StandView(be.layout())
    qtbot.addWidget(v)
    v.resize(500, 600)
    v.show()
    qtbot.waitExposed(v)
    assert v.ensure_ready()
    threads = []
    orig = v.apply

    def apply(snap):
        threads.append(threading.current_thread())
        orig(snap)
    v.apply = apply
    qtbot.waitUntil(lambda: v.n_pictures >= 1, timeout=20000)
    qtbot.wait(600)
    n0, s0 = v.n_pictures, v.n_renders
    qtbot.wait(800)
    assert v.n_renders == s0, "rendered although nothing changed"
    sess = be.new_session(14)
    t0 = v.n_renders
    for i in range(200):                        # far faster than any render rate
        v.set_state({}, [])
        v.set_step(sess.steps[i % len(sess.steps)])
        qtbot.wait(5)
    qtbot.wait(400)
    made = v.n_renders - t0
    assert 1 <= made <= 1 + 2.2 * v3.MAX_FPS * 1.5, made     # ~1.4 s of updates
    gaps = np.diff(v.render_times[-made - 1:])
    assert gaps.min() >= 0.9 / v3.MAX_FPS, gaps
    main = threading.main_thread()
    assert threads and all(t is not main and t.name.startswith("render-") for t in threads)
    assert isinstance(v.bridge, QObject) and v.n_pictures > n0
    assert QApplication.instance() is not None
    v.close_view()


def test_explorer_frames_on_the_stand(qtbot, tmp_path, artifacts_dir):
    """The explorer's 3D tab: every frame of the solution labelled by name with X/Y/Z axis
    labels in red/green/blue, at its object's place on the stand (theodolites where the stand
    picture has them, the internal frame at the tracker, the cube at the cube), not in a row."""
    from staralign.app.gui import view3d as v3
    from staralign.app.gui.app import build_window
    w = build_window(_args(tmp_path, delay=0.01))
    qtbot.addWidget(w)
    w.resize(1600, 1000)
    w.show()
    qtbot.waitUntil(lambda: w.ready, timeout=30000)
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.backend.is_connected(d.id) for d in w.backend.devices()),
                    timeout=10000)
    with qtbot.waitSignal(w.scan_finished, timeout=60000):
        w.start_scan(10)
    ex = w.explorer
    w.tabs.setCurrentWidget(ex)
    ex.tabs.setCurrentWidget(ex.frames3d)
    f3 = ex.frames3d
    qtbot.waitUntil(lambda: f3.plotter is not None and f3.n_pictures >= 1, timeout=20000)
    assert f3.render_now()
    lay = w.backend.layout()
    names = set(f3.frames)
    assert {"T1", "T2", "T3", lay["internal"], lay["cube_frame"]} <= names
    sp = f3.stand_positions
    for tid, t in lay["theodolites"].items():
        assert np.allclose(sp[tid], t["position"])
    assert np.allclose(sp[lay["internal"]], lay["tracker"])
    assert np.allclose(sp[lay["cube_frame"]], lay["cube"])
    pts = np.array([f3.positions[n] for n in names])
    assert np.linalg.matrix_rank(pts - pts.mean(axis=0), tol=0.05) >= 2    # not on a line
    # drawn where they are, moved apart only as far as needed to be readable
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(pts) for b in pts[i + 1:]]
    assert min(gaps) >= 2.1 * f3.axis_m
    for n in sp:
        assert np.linalg.norm(f3.positions[n] - sp[n]) < 2.5 * f3.axis_m
    for n in names:
        assert f3._texts[f"{n}-label"].GetInput() == n
        o, md = f3.drawn_axes(n)
        for i, name in enumerate("XYZ"):
            t = f3._texts[f"{n}-{i}"]
            assert t.GetInput() == name
            assert _hex(t.GetTextProperty().GetColor()) == v3.AXIS_COLORS[i]
            assert np.allclose(t.GetPositionCoordinate().GetValue(),
                               o + (f3.axis_m + 0.04) * md[i])
    # every frame's origin is inside the picture
    xy = _display_xy(f3, pts)
    vw, vh = f3.plotter.renderer.GetSize()
    assert (xy > 0).all() and (xy[:, 0] < vw).all() and (xy[:, 1] < vh).all()
    assert "nominal axes" in f3.legend.text() and "x300" in f3.legend.text()
    w.grab().save(str(artifacts_dir / "gui_3d_explorer_1600x1000.png"))
    f3.grab().save(str(artifacts_dir / "gui_3d_explorer_view.png"))
    w.close()


def test_russian_3d_view(qtbot, qapp, tmp_path, artifacts_dir):
    """The 3D view's legend, caption and labels in Russian (screens at 1366x768 before the
    scan and on a star point)."""
    from staralign.app.gui.app import build_window, install_translator
    tr = install_translator(qapp, "ru")
    assert tr is not None
    try:
        w = build_window(_args(tmp_path, delay=0.05))
        qtbot.addWidget(w)
        w.resize(1366, 768)
        w.show()
        qtbot.waitUntil(lambda: w.ready, timeout=30000)
        v = w.view3d
        assert [t for _, t in v.legend_entries()][:3] == ["ось X", "ось Y", "ось Z"]
        assert v.follow.text() != "Follow the scan"
        v.render_now()
        w.grab().save(str(artifacts_dir / "gui_3d_before_ru_1366x768.png"))
        w.connect_all()
        qtbot.waitUntil(lambda: all(w.backend.is_connected(d.id) for d in w.backend.devices()),
                        timeout=10000)
        finished = []
        w.scan_finished.connect(finished.append)
        w.start_scan(10)
        qtbot.waitUntil(lambda: v.step is not None and v.step.kind == "star"
                        and v.step.point >= 3, timeout=60000)
        assert "Star point" not in v.caption.text() and "T3" in v.caption.text()
        # the caption names the point being taken (not the first star point's any more)
        st = v.step
        assert v.caption.text() == v.tr(
            "Star point %1: the beam from %2 into the star tracker; the detector above it"
        ).replace("%1", str(st.point + 1)).replace("%2", st.device)
        v.render_now()
        w.grab().save(str(artifacts_dir / "gui_3d_star_ru_1366x768.png"))
        qtbot.waitUntil(lambda: bool(finished), timeout=60000)
        w.close()
    finally:
        qapp.removeTranslator(tr)


def test_the_3d_views_meshes_hold_the_points_and_cells_they_are_given():
    """The stand view's line and point meshes (plain VTK, updated in place on the render
    thread): after each set, VTK's points are the given ones and the cells pair them up
    (segments) or take one each (vertices), also when the count changes."""
    import numpy as np
    from staralign.app.gui.view3d import _Cells
    from vtkmodules.util.numpy_support import vtk_to_numpy

    rng = np.random.default_rng(3)
    lines, verts = _Cells(2), _Cells(1)
    for n in (4, 10, 2, 10):
        pts = rng.normal(size=(n, 3))
        lines.set(pts)
        verts.set(pts[: n // 2])
        got = vtk_to_numpy(lines.data.GetPoints().GetData())
        assert np.array_equal(got, pts)
        assert lines.data.GetNumberOfLines() == n // 2 and lines.data.GetNumberOfVerts() == 0
        ends = [[lines.data.GetCell(i).GetPointId(k) for k in (0, 1)] for i in range(n // 2)]
        assert ends == [[2 * i, 2 * i + 1] for i in range(n // 2)]
        assert np.array_equal(vtk_to_numpy(verts.data.GetPoints().GetData()), pts[: n // 2])
        assert verts.data.GetNumberOfVerts() == n // 2 and verts.data.GetNumberOfLines() == 0
