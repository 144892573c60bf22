"""Live 3D view of the stand, rendered off the GUI thread.

The scene is VTK (meshes made with pyvista) drawn into an offscreen render window (EGL, else
VTK's default offscreen window) by a render thread of its own; the GUI thread only copies the
finished picture onto the widget (:class:`OffscreenView`). VTK's Python wrapping releases the
GIL while it renders, so a slow software-GL render never holds up the event loop.

Nothing is drawn when data arrive (``set_state``, ``set_step``): they mark the scene dirty, and
a timer (or the main window's refresh timer, :meth:`StandView.tick`) hands the render thread
one snapshot of what changed, at most ``MAX_FPS`` times a second and never while a render is
still under way; the persistent actors are updated in place (no actor is re-created).

The camera follows the reading being taken: a star point frames the star tracker, its cube,
the beam and the detector; an autocollimation frames the cube and the theodolite looking at
its face; a sighting the two theodolites; before a scan the whole stand. Dragging orbits,
the wheel zooms; either stops the following until "Follow the scan" is ticked again.

Arcsecond misalignments are invisible at true scale, so the misalignment of the cube frame
with respect to the internal frame is drawn multiplied by ``exaggeration`` and the residuals
(measured minus predicted star position on the detector) by ``exaggeration * RESIDUAL_GAIN``,
with a scale bar saying how many arcseconds its length is.
"""
from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from PySide6.QtCore import QObject, Qt, QTimer, Signal
from PySide6.QtGui import QImage, QPainter
from PySide6.QtWidgets import QCheckBox, QHBoxLayout, QLabel, QSlider, QVBoxLayout, QWidget

RESIDUAL_GAIN = 10.0
# the frame triads in the conventional RGB: X red, Y green, Z blue
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
# star directions and their residuals: colours that no triad axis uses
MEASURED_COLOR = "#ff7f0e"     # orange
PREDICTED_COLOR = "#00bcd4"    # cyan
RESIDUAL_COLOR = "#9467bd"     # purple
BEAM_COLOR = "#ffd700"         # the star beam from the projection theodolite
SIGHT_COLOR = "#e377c2"        # pink: the line of sight of the reading being taken
SCALE_COLOR = "#000000"        # the detector's scale bar
# the objects
TRACKER_COLOR = "#4c4c4c"
LENS_COLOR = "#262626"
CUBE_COLOR = "#aec7e8"
BRACKET_COLOR = "#bcbd22"
BRACKET_CUBE_COLOR = "#ffbb78"
THEODOLITE_COLOR = "#7f7f7f"
PROJECTION_COLOR = "#8c564b"
TABLE_COLOR = "#e8e4da"
DETECTOR_COLOR = "#f2f2f2"
#: direction from the stand toward the camera (an oblique view from above, T1 nearest)
VIEW_VECTOR = (-0.35, -1.0, 0.9)
#: the framed points fill at most 1/FRAME_MARGIN of the view's width and height
FRAME_MARGIN = 1.12
#: room kept in view around a theodolite's label (m from its head)
LABEL_ROOM = ((0.0, 0.0, 0.26), (0.16, 0.0, 0.2), (-0.16, 0.0, 0.2), (0.0, 0.16, 0.2),
              (0.0, -0.16, 0.2))
#: at most this many renders a second
MAX_FPS = 5.0
#: the render thread's (and its rasteriser threads') niceness: below the GUI thread
RENDER_NICENESS = 10
#: threads of Mesa's software rasteriser (llvmpipe) when the process has not set any
RASTER_THREADS = 1
#: the detector, drawn enlarged above the tracker: its side (m) and height over the tracker
DETECTOR_SIDE_M = 0.26
DETECTOR_RISE_M = 0.30
#: the picture's formats, looked up here on the GUI thread: the render thread then touches
#: no Qt type or enum for the first time (PySide6 creates them lazily, not thread-safely)
_FORMAT_READ, _FORMAT_SHOWN = QImage.Format.Format_RGB888, QImage.Format.Format_RGB32


def exaggerate(m_rel: np.ndarray, k: float) -> np.ndarray:
    """``exp(k log m_rel)``: the same rotation axis, ``k`` times the angle."""
    from staralign.core.rotations import matrix_to_rotvec, rotvec_to_matrix
    return rotvec_to_matrix(k * matrix_to_rotvec(m_rel))


def fov_coords(v) -> tuple[float, float]:
    """Field-of-view angles (deg) of a unit vector in the internal frame (z = boresight), as
    the field-of-view plot has them."""
    return math.degrees(math.atan2(v[0], v[2])), math.degrees(math.atan2(v[1], v[2]))


def nice_arcsec(target: float) -> float:
    """The 1-2-5 value nearest below ``target`` (arcsec) for a scale bar."""
    e = math.floor(math.log10(target))
    for m in (5, 2, 1):
        if m * 10 ** e <= target:
            return float(m * 10 ** e)
    return float(10 ** e)


def frame_camera(pts: np.ndarray, view_vector, size: tuple[int, int],
                 view_angle: float = 30.0) -> tuple[tuple, tuple, tuple]:
    """(position, focal point, view up) of a perspective camera looking along
    ``-view_vector`` so that every point of ``pts`` is inside a view of ``size`` px with the
    ``FRAME_MARGIN``, as close as that allows (the stand's z is up)."""
    fwd = -np.asarray(view_vector, float)
    fwd /= np.linalg.norm(fwd)                 # camera -> focal point
    right = np.cross(fwd, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    tv = math.tan(math.radians(view_angle) / 2) / FRAME_MARGIN
    th = tv * size[0] / size[1]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    q = pts - centre
    qr, qu = q @ right, q @ up
    centre = centre + right * (qr.max() + qr.min()) / 2 + up * (qu.max() + qu.min()) / 2
    q = pts - centre
    qr, qu, qf = q @ right, q @ up, q @ fwd
    # a point at depth (d + qf) from the camera is inside when |qr| <= (d + qf) tan(h/2)
    d = float(max(np.max(np.abs(qr) / th - qf), np.max(np.abs(qu) / tv - qf), 0.3))
    return tuple(centre - d * fwd), tuple(centre), tuple(up)


def _rgb(hex_color: str) -> tuple[float, float, float]:
    h = hex_color.lstrip("#")
    return tuple(int(h[i:i + 2], 16) / 255 for i in (0, 2, 4))


@dataclass
class Snapshot:
    """What the render thread draws next (made on the GUI thread, read on the render one)."""

    seq: int
    size: tuple[int, int]
    camera: tuple                 # position, focal point, view up, view angle
    payload: object = None        # the view's own data (StandState, frames...)


class _Renderer(threading.Thread):
    """Owns the offscreen render window; renders the latest snapshot, one at a time."""

    def __init__(self, view: OffscreenView):
        super().__init__(name=f"render-{type(view).__name__}", daemon=True)
        self.view = view
        self.cv = threading.Condition()
        self.lock = threading.Lock()        # held while the scene is updated and drawn
        self.pending: Snapshot | None = None
        self.busy = False
        self.stop = False
        self.done_seq = 0
        self.last: tuple | None = None       # (picture, seq, seconds) of the last render
        self.render_window = None

    def submit(self, snap: Snapshot) -> None:
        with self.cv:
            self.pending = snap             # the latest wins: an unrendered one is dropped
            self.cv.notify()

    def wait_for(self, seq: int, timeout: float) -> bool:
        end = time.monotonic() + timeout
        with self.cv:
            while self.done_seq < seq and not self.stop:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self.cv.wait(left)
        return self.done_seq >= seq

    def shutdown(self) -> None:
        with self.cv:
            self.stop = True
            self.cv.notify_all()
        if self.is_alive():
            self.join(10)

    def _open(self, renderer):
        """An EGL window (no X, no window system: usable from this thread), else VTK's
        default window offscreen."""
        from vtkmodules.vtkRenderingCore import vtkRenderWindow
        # Mesa's software rasteriser would otherwise take every core for each picture, and
        # the GUI thread is then late by the length of a render
        os.environ.setdefault("LP_NUM_THREADS", str(RASTER_THREADS))
        try:
            from vtkmodules.vtkRenderingOpenGL2 import vtkEGLRenderWindow
        except ImportError:                # a VTK built without EGL
            rw = vtkRenderWindow()
        else:
            rw = vtkEGLRenderWindow()
        rw.SetOffScreenRendering(True)
        rw.AddRenderer(renderer)
        return rw

    def run(self) -> None:
        v = self.view
        if hasattr(os, "setpriority"):     # POSIX: the GUI thread first when the CPU is short
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), RENDER_NICENESS)
        try:
            self.render_window = v.scene.render_window = self._open(v.scene.renderer)
        except Exception as exc:           # no offscreen GL at all: the view says why
            v.bridge.failed.emit(str(exc))
            return
        while True:
            with self.cv:
                while self.pending is None and not self.stop:
                    self.cv.wait()
                if self.stop:
                    break
                snap, self.pending = self.pending, None
                self.busy = True
            t0 = time.perf_counter()
            try:
                img = self._render(snap)
            except Exception as exc:       # a scene that cannot be drawn: the view says why
                with self.cv:
                    self.stop = True
                    self.cv.notify_all()
                v.bridge.failed.emit(f"{type(exc).__name__}: {exc}")
                break
            secs = time.perf_counter() - t0
            with self.cv:
                self.busy = False
                self.done_seq = snap.seq
                self.last = (img, snap.seq, secs)
                self.cv.notify_all()
            v.bridge.image.emit(img, snap.seq, secs)
        with self.lock:
            if self.render_window is not None:
                self.render_window.Finalize()

    def _render(self, snap: Snapshot) -> QImage:
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkCommonCore import vtkUnsignedCharArray
        v = self.view
        with self.lock:
            w, h = snap.size
            rw = self.render_window
            if tuple(rw.GetSize()) != (w, h):
                rw.SetSize(w, h)
            v.apply(snap)
            cam = v.scene.camera
            pos, focal, up, angle = snap.camera
            cam.SetPosition(*pos)
            cam.SetFocalPoint(*focal)
            cam.SetViewUp(*up)
            cam.SetViewAngle(angle)
            v.scene.renderer.ResetCameraClippingRange()
            rw.Render()
            pixels = vtkUnsignedCharArray()
            rw.GetRGBACharPixelData(0, 0, w - 1, h - 1, 0, pixels)
            rgb = np.ascontiguousarray(vtk_to_numpy(pixels).reshape(h, w, 4)[::-1, :, :3])
            # converted here to the format the widget paints without converting: a copy,
            # made while ``rgb``, which the first QImage only points into, is still held
            img = QImage(rgb.data, w, h, 3 * w, _FORMAT_READ).convertToFormat(_FORMAT_SHOWN)
            return img


class _Bridge(QObject):
    """Signals of the render thread, delivered on the GUI thread (queued)."""

    image = Signal(QImage, int, float)
    failed = Signal(str)


def label_font(bold: bool = False) -> str:
    """DejaVu Sans (Latin, Cyrillic, Greek) as shipped by matplotlib, a pyvista dependency."""
    import importlib.util
    root = importlib.util.find_spec("matplotlib").submodule_search_locations[0]
    name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
    return f"{root}/mpl-data/fonts/ttf/{name}"


class _Scene:
    """The VTK side of a view: its renderer and camera (the render thread's window draws
    them). ``renderer.WorldToDisplay`` projects through the last rendered camera."""

    def __init__(self):
        import pyvista as pv

        # the OpenGL and FreeType implementations register themselves as the factories of
        # vtkRenderer, vtkActor, the mappers and text: imported before any is made
        import vtkmodules.vtkRenderingFreeType  # noqa: F401
        import vtkmodules.vtkRenderingOpenGL2  # noqa: F401
        from vtkmodules.vtkRenderingCore import vtkLightKit, vtkRenderer
        self.renderer = vtkRenderer()
        self.renderer.SetBackground(1.0, 1.0, 1.0)
        vtkLightKit().AddLightsToRenderer(self.renderer)
        self.camera = pv.Camera()
        self.renderer.SetActiveCamera(self.camera)
        self.render_window = None

    def add(self, mesh, color: str, *, line_width: float = 1.0, opacity: float = 1.0,
            point_size: float = 0.0, lighting: bool = True):
        from vtkmodules.vtkRenderingCore import vtkActor, vtkPolyDataMapper
        m = vtkPolyDataMapper()
        m.SetInputData(mesh)
        m.ScalarVisibilityOff()
        a = vtkActor()
        a.SetMapper(m)
        p = a.GetProperty()
        p.SetColor(*_rgb(color))
        p.SetOpacity(opacity)
        p.SetLineWidth(line_width)
        if point_size:
            p.SetPointSize(point_size)
            p.RenderPointsAsSpheresOn()
        if not lighting:
            p.LightingOff()
        self.renderer.AddActor(a)
        return a

    def text(self, text: str, color: str = "#000000", size: int = 14, bold: bool = False,
             align: str = "center"):
        """A label at a world position (``SetPosition`` of its ``GetPositionCoordinate``),
        drawn over the scene, always readable."""
        from vtkmodules.vtkRenderingCore import vtkTextActor
        a = vtkTextActor()
        a.SetInput(text)
        tp = a.GetTextProperty()
        tp.SetColor(*_rgb(color))
        tp.SetFontSize(size)
        tp.SetBold(bold)
        tp.SetJustification({"left": 0, "center": 1, "right": 2}[align])
        tp.SetVerticalJustificationToCentered()
        # a font with Cyrillic: VTK's built-in Arial has Latin letters only (the Russian
        # labels were drawn "T1 ()")
        tp.SetFontFamily(tp.GetFontFamilyFromString("File"))
        tp.SetFontFile(label_font(bold))
        a.GetPositionCoordinate().SetCoordinateSystemToWorld()
        self.renderer.AddViewProp(a)
        return a


class _Picture(QWidget):
    """Shows the last rendered picture; drag to orbit, wheel to zoom."""

    resized = Signal()
    orbit = Signal(float, float)      # degrees azimuth, elevation
    zoom = Signal(float)              # factor (> 1: closer)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.image: QImage | None = None
        self._drag = None
        self.setMinimumSize(120, 120)
        self.setAttribute(Qt.WA_OpaquePaintEvent)

    def paintEvent(self, ev):  # noqa: N802 (Qt API)
        p = QPainter(self)
        if self.image is None:
            p.fillRect(self.rect(), Qt.white)
        else:
            p.drawImage(self.rect(), self.image)
        p.end()

    def resizeEvent(self, ev):  # noqa: N802
        super().resizeEvent(ev)
        self.resized.emit()

    def mousePressEvent(self, ev):  # noqa: N802
        self._drag = ev.position()

    def mouseMoveEvent(self, ev):  # noqa: N802
        if self._drag is not None:
            d = ev.position() - self._drag
            self._drag = ev.position()
            self.orbit.emit(-0.4 * d.x(), 0.4 * d.y())

    def mouseReleaseEvent(self, ev):  # noqa: N802
        self._drag = None

    def wheelEvent(self, ev):  # noqa: N802
        self.zoom.emit(1.1 ** (ev.angleDelta().y() / 120.0))


class OffscreenView(QWidget):
    """A 3D picture rendered by its own thread (see the module's docstring). Subclasses
    build the scene (:meth:`build`, GUI thread, once), update it from a snapshot's payload
    (:meth:`apply`, render thread) and say what to draw next (:meth:`payload`) and where
    the camera goes (:meth:`auto_camera`)."""

    rendered = Signal(float)   # seconds the last render took (update, draw, read back)

    def __init__(self, parent=None, fps: float = MAX_FPS):
        super().__init__(parent)
        self.plotter: _Scene | None = None       # the scene, once ready
        self.scene: _Scene | None = None
        self.picture = _Picture()
        self.picture.resized.connect(self._on_resized)
        self.picture.orbit.connect(self._on_orbit)
        self.picture.zoom.connect(self._on_zoom)
        self.bridge = _Bridge()
        self.bridge.image.connect(self._on_image)
        self.bridge.failed.connect(self._on_failed)
        self._thread: _Renderer | None = None
        self.dirty = True
        self.n_renders = 0           # renders handed to the render thread
        self.n_pictures = 0          # pictures it delivered
        self.last_render_s = 0.0
        self.render_times: list[float] = []     # monotonic time of every submitted render
        self._seq = 0
        self._shown_seq = 0
        self._min_interval = 1.0 / fps
        self._last_submit = -1e9
        self._cam: tuple | None = None           # set by the user's orbit / zoom
        self.follow = QCheckBox(self.tr("Follow the scan"))
        self.follow.setChecked(True)
        self.follow.setToolTip(self.tr("The camera frames the reading being taken; dragging "
                                       "the view (orbit) or the wheel (zoom) stops this"))
        self.follow.toggled.connect(self._on_follow)
        self.timer = QTimer(self)
        self.timer.setInterval(int(1000 / fps))
        self.timer.timeout.connect(self._tick)
        self._external = False

    # -- to be provided by a subclass
    def build(self, scene: _Scene) -> None:
        raise NotImplementedError

    def apply(self, snap: Snapshot) -> None:
        raise NotImplementedError

    def payload(self):
        raise NotImplementedError

    def auto_camera(self, size: tuple[int, int]) -> tuple:
        raise NotImplementedError

    # -- common
    def start_view(self) -> None:
        """Build the scene and start the render thread (needs pyvista/VTK)."""
        self.scene = _Scene()
        self.build(self.scene)
        self._thread = _Renderer(self)
        self.plotter = self.scene
        self._thread.start()
        self.dirty = True
        if not self._external:
            self.timer.start()

    def viewport_size(self) -> tuple[int, int]:
        """The picture's size (device px): the render window's size."""
        r = self.picture.devicePixelRatioF()
        return max(1, round(self.picture.width() * r)), max(1, round(self.picture.height() * r))

    def camera_now(self) -> tuple:
        """(position, focal point, up, view angle) the next render uses."""
        if self._cam is not None and not self.follow.isChecked():
            return self._cam
        return self.auto_camera(self.viewport_size())

    def tick(self) -> None:
        """Hand the render thread a snapshot if the scene changed, no render is under way
        and the last one is at least 1/MAX_FPS s ago (the main window calls this from its
        refresh timer)."""
        self._tick()

    def use_external_clock(self) -> None:
        """Stop the view's own timer: someone calls :meth:`tick`."""
        self._external = True
        self.timer.stop()

    def render_now(self, timeout: float = 20.0) -> bool:
        """Render what is current and wait for the picture (before a screenshot)."""
        if self._thread is None:
            return False
        seq = self._submit()
        ok = self._thread.wait_for(seq, timeout)
        if ok:                # the queued signal brings the same picture later: take it now
            self._on_image(*self._thread.last)
        return ok

    def close_view(self) -> None:
        self.timer.stop()
        if self._thread is not None:
            self._thread.shutdown()
            self._thread = None
        self.plotter = None

    def _submit(self) -> int:
        self._seq += 1
        self.dirty = False
        self._last_submit = time.monotonic()
        self.render_times.append(self._last_submit)
        self.n_renders += 1
        self._thread.submit(Snapshot(self._seq, self.viewport_size(), self.camera_now(),
                                     self.payload()))
        return self._seq

    def _tick(self) -> None:
        t = self._thread
        if t is None or not self.dirty or t.busy or t.pending is not None:
            return
        if time.monotonic() - self._last_submit < self._min_interval * 0.95:
            return
        self._submit()

    def _on_image(self, img: QImage, seq: int, secs: float) -> None:
        if seq <= self._shown_seq:
            return
        self._shown_seq = seq
        self.picture.image = img
        self.picture.update()
        self.n_pictures += 1
        self.last_render_s = secs
        self.rendered.emit(secs)

    def _on_failed(self, why: str) -> None:
        self.plotter = None
        self._thread = None
        self.picture.image = None
        self.picture.setToolTip(self.tr("3D view unavailable: %1").replace("%1", why))

    def _on_resized(self) -> None:
        self.dirty = True

    def _user_camera(self) -> tuple:
        if self._cam is None or self.follow.isChecked():
            self._cam = self.auto_camera(self.viewport_size())
        return self._cam

    def _on_orbit(self, az: float, el: float) -> None:
        import pyvista as pv
        pos, focal, up, angle = self._user_camera()
        c = pv.Camera()
        c.SetPosition(*pos)
        c.SetFocalPoint(*focal)
        c.SetViewUp(*up)
        c.Azimuth(az)
        c.Elevation(el)
        c.OrthogonalizeViewUp()
        self._cam = (c.GetPosition(), c.GetFocalPoint(), c.GetViewUp(), angle)
        self._stop_following()

    def _on_zoom(self, f: float) -> None:
        pos, focal, up, angle = self._user_camera()
        p, fp = np.asarray(pos), np.asarray(focal)
        self._cam = (tuple(fp + (p - fp) / f), focal, up, angle)
        self._stop_following()

    def _stop_following(self) -> None:
        self.follow.blockSignals(True)
        self.follow.setChecked(False)
        self.follow.blockSignals(False)
        self.dirty = True

    def _on_follow(self, on: bool) -> None:
        if on:
            self._cam = None
        self.dirty = True


@dataclass
class StandState:
    """One snapshot of what the stand view draws."""

    attitudes: dict
    stars: list
    step: object
    k: float
    labels: dict = field(default_factory=dict)    # object -> label text (translated)


class StandView(OffscreenView):
    """The stand in 3D with its legend and exaggeration slider (see the module's docstring)."""

    def __init__(self, layout: dict | None = None, parent=None, fps: float = MAX_FPS):
        super().__init__(parent, fps)
        self.stand = layout
        self.exaggeration = 300.0
        self.attitudes: dict = {}
        self.stars: list = []
        self.step = None
        self._actors: dict = {}
        self._texts: dict = {}
        self._last_pts: dict[str, np.ndarray] = {}
        v = QVBoxLayout(self)
        v.setContentsMargins(0, 0, 0, 0)
        self._holder = QVBoxLayout()
        self._placeholder = QLabel(self.tr("Loading the 3D view..."))
        self._placeholder.setAlignment(Qt.AlignCenter)
        self._holder.addWidget(self._placeholder)
        v.addLayout(self._holder, 1)
        self.caption = QLabel()
        self.caption.setObjectName("view3d-caption")
        self.caption.setWordWrap(True)
        v.addWidget(self.caption)
        # what every object and colour of the view is (updated with the exaggeration)
        self.legend = QLabel()
        self.legend.setObjectName("view3d-legend")
        self.legend.setWordWrap(True)
        self.legend.setTextFormat(Qt.RichText)
        small = self.legend.font()
        small.setPointSizeF(small.pointSizeF() * 0.85)
        self.legend.setFont(small)
        v.addWidget(self.legend)
        row = QHBoxLayout()
        self.ex_label = QLabel()
        self.ex_title = QLabel(self.tr("Residual exaggeration"))
        row.addWidget(self.ex_title)
        self.slider = QSlider(Qt.Horizontal)
        self.slider.setRange(0, 50)           # 10^(s/10): 1 .. 100000
        self.slider.setValue(int(round(10 * np.log10(self.exaggeration))))
        self.slider.valueChanged.connect(self._on_slider)
        self.slider.setMinimumWidth(80)
        tip = self.tr("Arcsecond errors are invisible at true scale: the residuals (measured "
                      "minus predicted star direction) are drawn this many times larger, the "
                      "cube's misalignment to the internal frame %1 times less").replace(
                          "%1", f"{RESIDUAL_GAIN:g}")
        for wdg in (self.ex_title, self.slider, self.ex_label):
            wdg.setToolTip(tip)
        row.addWidget(self.slider, 1)
        row.addWidget(self.ex_label)
        row.addWidget(self.follow)
        v.addLayout(row)
        self._update_label()

    # -- public
    def set_layout(self, layout: dict) -> None:
        """The stand picture from the stand profile (``Backend.layout()``); needed before
        :meth:`ensure_ready`. The attitudes drawn on it come from the estimates
        (:meth:`set_state`)."""
        self.stand = layout

    def ensure_ready(self) -> bool:
        """Build the scene and start its render thread (imports pyvista); safe to call many
        times."""
        if self.plotter is not None:
            return True
        if self.stand is None:
            return False
        try:
            import pyvista  # noqa: F401  (the meshes)
            self.start_view()
        except Exception as exc:  # no VTK: keep the GUI usable without the 3D view
            self._placeholder.setText(self.tr("3D view unavailable: %1").replace(
                "%1", str(exc)))
            return False
        self._holder.removeWidget(self._placeholder)
        self._placeholder.deleteLater()
        self._holder.addWidget(self.picture)
        self._update_label()
        return True

    def set_exaggeration(self, k: float) -> None:
        self.slider.setValue(int(round(10 * np.log10(max(1.0, k)))))

    def set_state(self, attitudes: dict, stars: list) -> None:
        """New data (cheap: only marks the scene dirty; the timer renders). ``attitudes``:
        frame -> ``M[frame <- stand]`` of the current solution; ``stars``: StarPoints."""
        self.attitudes, self.stars = dict(attitudes or {}), list(stars or [])
        self.dirty = True

    def set_step(self, step) -> None:
        """The reading being taken (a ``Step``; None: no scan), which the camera frames."""
        key = None if step is None else (step.index, step.kind, step.device, step.target)
        if key != getattr(self, "_step_key", None):
            self._step_key = key
            self.step = step
            self._update_label()
            self.dirty = True

    # -- geometry (world = stand axes, m)
    def _m_int(self, attitudes=None) -> np.ndarray:
        st = self.stand
        m = (attitudes if attitudes is not None else self.attitudes).get(
            st.get("internal", "st1.internal"))
        return np.asarray(st["nominal_int_from_stand"] if m is None else m, float)

    def stand_points(self) -> dict[str, np.ndarray]:
        """World positions (stand axes, m) of the whole stand: the theodolites (head, foot
        of the base, label), both cubes, the star tracker and the tips of its axes and
        boresight at the nominal attitude."""
        st = self.stand
        pts: dict[str, np.ndarray] = {}
        for tid, th in st["theodolites"].items():
            pos = np.asarray(th["position"], float)
            pts[tid] = pos
            pts[f"{tid}-foot"] = pos - (0, 0, 0.35)
            for i, d in enumerate(LABEL_ROOM):
                pts[f"{tid}-label-{i}"] = pos + d
        trk = np.asarray(st["tracker"], float)
        m_int = np.asarray(st["nominal_int_from_stand"], float)
        pts["tracker"] = trk
        pts["cube"] = np.asarray(st["cube"], float)
        pts["bracket"] = np.asarray(st["bracket"], float)
        for i in range(3):
            pts[f"tracker-axis-{i}"] = trk + 0.45 * m_int[i]
        pts["tracker-boresight"] = trk + 0.7 * m_int[2]
        return pts

    def tracker_cube_corners(self) -> np.ndarray:
        """The corners (world) of the star tracker's box and of its cube, as drawn."""
        st = self.stand
        m = self._m_int(self.attitudes)
        trk = np.asarray(st["tracker"], float)
        cube = np.asarray(st["cube"], float)
        out = []
        for sx in (-1, 1):
            for sy in (-1, 1):
                for sz in (0, 1):
                    out.append(trk + m.T @ (0.07 * sx, 0.07 * sy, -0.18 * sz))
                    out.append(cube + m.T @ (0.025 * sx, 0.025 * sy, 0.05 * sz - 0.025))
        return np.array(out)

    def detector(self, attitudes=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The detector as drawn: centre, its x and y axes (the internal frame's, world) and
        metres per degree of field."""
        m = self._m_int(attitudes)
        c = np.asarray(self.stand["tracker"], float) + (0.0, 0.0, DETECTOR_RISE_M)
        return c, m[0], m[1], DETECTOR_SIDE_M / float(self.stand.get("fov_deg", 20.0))

    def residual_scale(self) -> tuple[float, float]:
        """(arcsec, metres) of the detector's scale bar at the current exaggeration: a 1-2-5
        number of arcseconds drawn about a quarter of the detector long."""
        fov = float((self.stand or {}).get("fov_deg", 20.0))
        return self.residual_scale_for(self.exaggeration, DETECTOR_SIDE_M / fov)

    def focus_points(self, step=None) -> dict[str, np.ndarray]:
        """What the camera frames for ``step`` (default: the current one; None: the stand)."""
        step = self.step if step is None else step
        st = self.stand
        if step is None:
            return self.stand_points()
        theos = st["theodolites"]
        pts: dict[str, np.ndarray] = {}
        if step.kind == "star":
            for i, p in enumerate(self.tracker_cube_corners()):
                pts[f"tc-{i}"] = p
            c, u, w, _ = self.detector()
            h = DETECTOR_SIDE_M / 2 + 0.03
            for i, (a, b) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
                pts[f"detector-{i}"] = c + h * (a * u + b * w)
            trk = np.asarray(st["tracker"], float)
            t3 = np.asarray(theos[st.get("projection", "T3")]["position"], float)
            pts["beam"] = trk + 0.25 * (t3 - trk) / np.linalg.norm(t3 - trk)
            return pts
        dev = theos.get(step.device)
        if dev is not None:
            pos = np.asarray(dev["position"], float)
            pts[step.device] = pos
            pts[f"{step.device}-foot"] = pos - (0, 0, 0.35)
            for i, d in enumerate(LABEL_ROOM):
                pts[f"{step.device}-label-{i}"] = pos + d
        if step.kind == "sighting" and step.target in theos:
            pos = np.asarray(theos[step.target]["position"], float)
            pts[step.target] = pos
            pts[f"{step.target}-foot"] = pos - (0, 0, 0.35)
        elif step.kind == "autocollimation":
            c = self._cube_pos(step.frame)
            for a in (-1, 1):
                for b in (-1, 1):
                    pts[f"cube-{a}{b}"] = c + (0.06 * a, 0.06 * b, 0.0)
        return pts

    def _cube_pos(self, frame: str) -> np.ndarray:
        st = self.stand
        if frame and frame == st.get("bracket_frame"):
            return np.asarray(st["bracket"], float)
        return np.asarray(st["cube"], float)

    def _view_vector(self, step) -> np.ndarray:
        st = self.stand
        if step is None:
            return np.asarray(VIEW_VECTOR, float)
        if step.kind == "star":
            # from in front of the tracker (the projection theodolite's side), above and a
            # little aside: the detector faces the camera, x to the right as in the FOV plot
            b = self._m_int()[2].copy()
            b[2] = 0.0
            b /= np.linalg.norm(b)
            side = np.cross(b, (0.0, 0.0, 1.0))
            return b + 0.55 * side + np.array([0.0, 0.0, 0.75])
        a = np.asarray(st["theodolites"][step.device]["position"], float) \
            if step.device in st["theodolites"] else np.zeros(3)
        if step.kind == "sighting" and step.target in st["theodolites"]:
            b = np.asarray(st["theodolites"][step.target]["position"], float)
        else:
            b = self._cube_pos(step.frame)
        los = b - a
        los[2] = 0.0
        n = np.cross(los, (0.0, 0.0, 1.0))
        n /= max(np.linalg.norm(n), 1e-9)
        if n @ np.asarray(VIEW_VECTOR) < 0:
            n = -n
        return n + np.array([0.0, 0.0, 0.8]) + 0.25 * los / max(np.linalg.norm(los), 1e-9)

    def auto_camera(self, size: tuple[int, int]) -> tuple:
        pts = np.array(list(self.focus_points().values()), float)
        pos, focal, up = frame_camera(pts, self._view_vector(self.step), size)
        return pos, focal, up, 30.0

    def project(self, world: np.ndarray, size: tuple[int, int] | None = None) -> np.ndarray:
        """Display coordinates (pixels, origin bottom left) of world points ``(n, 3)`` through
        the camera of the next render, for a view of ``size`` (default: the widget's)."""
        import pyvista as pv
        vw, vh = size or self.viewport_size()
        pos, focal, up, angle = self.camera_now() if size is None else self.auto_camera(size)
        cam = pv.Camera()
        cam.SetPosition(*pos)
        cam.SetFocalPoint(*focal)
        cam.SetViewUp(*up)
        cam.SetViewAngle(angle)
        vm = cam.GetCompositeProjectionTransformMatrix(vw / vh, -1.0, 1.0)
        m = np.array([[vm.GetElement(i, j) for j in range(4)] for i in range(4)], float)
        pts = np.atleast_2d(np.asarray(world, float))
        h = np.c_[pts, np.ones(len(pts))] @ m.T
        return (h[:, :2] / h[:, 3:4] + 1.0) / 2.0 * (vw, vh)

    def stand_fits(self, margin_px: float = 4.0, min_span: float = 0.6) -> bool:
        """All :meth:`focus_points` project inside the view (``margin_px`` from its edges)
        and span at least ``min_span`` of its width or height."""
        vw, vh = self.viewport_size()
        if min(vw, vh) < 20:
            return False
        xy = self.project(np.array(list(self.focus_points().values()), float))
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        inside = bool(np.all(lo >= margin_px) and hi[0] <= vw - margin_px
                      and hi[1] <= vh - margin_px)
        return inside and max((hi[0] - lo[0]) / vw, (hi[1] - lo[1]) / vh) >= min_span

    # -- legend
    def _on_slider(self, s: int) -> None:
        self.exaggeration = float(10 ** (s / 10.0))
        self._update_label()
        self.dirty = True

    def _update_label(self) -> None:
        k = self.exaggeration
        self.ex_label.setText(f"x{k * RESIDUAL_GAIN:,.0f}")     # the residuals' factor
        self.legend.setText(self.legend_html())
        self.caption.setText(self.caption_text())

    def caption_text(self) -> str:
        """What the camera shows now."""
        s = self.step
        if s is None:
            return self.tr("The stand (the camera follows the scan's readings)")
        if s.kind == "star":
            return self.tr("Star point %1: the beam from %2 into the star tracker; the "
                           "detector above it").replace(
                               "%1", str((s.point or 0) + 1)).replace("%2", s.device)
        if s.kind == "autocollimation":
            return self.tr("Autocollimation: %1 on the %2 face of %3").replace(
                "%1", s.device).replace("%2", s.face).replace("%3", s.frame)
        return self.tr("Sighting: %1 on %2").replace("%1", s.device).replace("%2", s.target)

    def legend_entries(self) -> list[tuple[str, str]]:
        """``(colour, text)`` of every colour of the view, as the legend shows them."""
        k = self.exaggeration
        arcsec, _ = self.residual_scale()
        return [
            (AXIS_COLORS[0], self.tr("X axis")), (AXIS_COLORS[1], self.tr("Y axis")),
            (AXIS_COLORS[2], self.tr("Z axis")),
            (MEASURED_COLOR, self.tr("measured star")),
            (PREDICTED_COLOR, self.tr("predicted star")),
            (RESIDUAL_COLOR, self.tr("residual x%1").replace("%1",
                                                             f"{k * RESIDUAL_GAIN:,.0f}")),
            (SCALE_COLOR, self.tr("scale bar: %1 arcsec of residual").replace(
                "%1", f"{arcsec:g}")),
            (BEAM_COLOR, self.tr("star beam")),
            (SIGHT_COLOR, self.tr("line of sight of the reading being taken")),
            (TRACKER_COLOR, self.tr("star tracker")),
            (LENS_COLOR, self.tr("its lens (toward the beam)")),
            (DETECTOR_COLOR, self.tr("its detector, enlarged, above it")),
            (CUBE_COLOR, self.tr("instrument cube (misalignment x%1)").replace(
                "%1", f"{k:,.0f}")),
            (BRACKET_COLOR, self.tr("bracket")),
            (BRACKET_CUBE_COLOR, self.tr("bracket cube")),
            (THEODOLITE_COLOR, self.tr("theodolite")),
            (PROJECTION_COLOR, self.tr("projection theodolite")),
            (TABLE_COLOR, self.tr("table")),
        ]

    def legend_html(self) -> str:
        items = "&nbsp;&nbsp; ".join(
            f'<span style="color:{c}; font-weight:bold">&#9632;</span>&nbsp;{t}'
            for c, t in self.legend_entries())
        return items + "<br>" + self.tr(
            "Triads X/Y/Z: the tracker's internal frame (long), its cube, the bracket cube. "
            "On the detector each star sits where it falls in the field of view; its arrow "
            "runs from the predicted to the measured position, exaggerated as the scale bar "
            "says.")

    # -- the scene
    def build(self, scene: _Scene) -> None:
        """The static stand (GUI thread, once) and the actors :meth:`apply` updates."""
        import pyvista as pv
        st = self.stand
        pos = np.array([th["position"] for th in st["theodolites"].values()]
                       + [st["tracker"], st["bracket"]], float)
        lo, hi = pos.min(axis=0) - 0.35, pos.max(axis=0) + 0.35     # the stand's footprint
        c = (lo + hi) / 2
        self._actors["table"] = (None, scene.add(
            pv.Plane(center=(c[0], c[1], pos[:, 2].min() - 0.35), i_size=hi[0] - lo[0],
                     j_size=hi[1] - lo[1]), TABLE_COLOR, lighting=False))
        for tid, th in st["theodolites"].items():
            p = np.asarray(th["position"], float)
            color = PROJECTION_COLOR if th["role"] == "projection" else THEODOLITE_COLOR
            self._actors[f"{tid}-base"] = (None, scene.add(
                pv.Cylinder(center=p - (0, 0, 0.2), direction=(0, 0, 1), radius=0.05,
                            height=0.3, resolution=24), color))
            self._actors[f"{tid}-head"] = (None, scene.add(
                pv.Sphere(radius=0.06, center=p, theta_resolution=16, phi_resolution=12),
                color))
            role = {"projection": self.tr("projection"), "reference": self.tr("reference"),
                    "autocollimating": self.tr("autocollimation")}.get(th["role"], "")
            t = scene.text(f"{tid}\n({role})" if role else tid, size=14, bold=True)
            t.GetPositionCoordinate().SetValue(*(p + (0, 0, 0.17)))
            self._texts[f"{tid}-label"] = t
        b = np.asarray(st["bracket"], float)
        self._actors["bracket"] = (None, scene.add(
            pv.Cube(center=b - (0, 0, 0.1), x_length=0.3, y_length=0.3, z_length=0.1),
            BRACKET_COLOR, opacity=0.6))
        # posed solids (their user matrix follows the estimates)
        self._solid("tracker", pv.Cube(center=(0, 0, -0.09), x_length=0.14, y_length=0.14,
                                       z_length=0.18), TRACKER_COLOR)
        self._solid("lens", pv.Cylinder(center=(0, 0, 0.02), direction=(0, 0, 1),
                                        radius=0.045, height=0.04, resolution=24), LENS_COLOR)
        self._solid("cube", pv.Cube(x_length=0.05, y_length=0.05, z_length=0.05), CUBE_COLOR,
                    opacity=0.9)
        self._solid("bracket-cube", pv.Cube(x_length=0.05, y_length=0.05, z_length=0.05),
                    BRACKET_CUBE_COLOR, opacity=0.9)
        self._solid("detector", pv.Plane(i_size=DETECTOR_SIDE_M, j_size=DETECTOR_SIDE_M),
                    DETECTOR_COLOR, lighting=False)
        # lines and points, their data replaced in place
        for name, color, width in (("rays", BEAM_COLOR, 2), ("sight", SIGHT_COLOR, 3),
                                   ("resid", RESIDUAL_COLOR, 2), ("scale", SCALE_COLOR, 3),
                                   ("detector-edge", TRACKER_COLOR, 1),
                                   ("detector-stem", TRACKER_COLOR, 1)):
            self._lines(name, color, width)
        for name, color in (("pred", PREDICTED_COLOR), ("meas", MEASURED_COLOR)):
            self._points(name, color)
        for frame, width, opacity in (("int-axes", 4, 1.0), ("cube-axes", 3, 1.0),
                                      ("bracket-axes", 2, 0.7)):
            for i, col in enumerate(AXIS_COLORS):
                self._lines(f"{frame}-{i}", col, width, opacity)
                t = scene.text("XYZ"[i], col, size=14, bold=True)
                self._texts[f"{frame}-{i}"] = t
        for name, text in (("tracker-label", self.tr("star tracker")),
                           ("cube-label", self.tr("cube")),
                           ("bracket-label", self.tr("bracket cube")),
                           ("detector-label", self.tr("detector (field of view)")),
                           ("scale-label", "")):
            self._texts[name] = scene.text(text, size=13, align="center" if name.startswith(
                "detector") else "left")

    def _solid(self, name, mesh, color, opacity=1.0, lighting=True):
        self._actors[name] = (mesh, self.scene.add(mesh, color, opacity=opacity,
                                                   lighting=lighting))

    def _lines(self, name, color, width, opacity=1.0):
        mesh = _Cells(2)
        self._actors[name] = (mesh, self.scene.add(mesh.data, color, line_width=width,
                                                   opacity=opacity, lighting=False))

    def _points(self, name, color):
        mesh = _Cells(1)
        self._actors[name] = (mesh, self.scene.add(mesh.data, color, point_size=7))

    def payload(self) -> StandState:
        return StandState(self.attitudes, self.stars, self.step, self.exaggeration)

    # -- render thread
    def _pose(self, name, center, m_frame_from_stand):
        mat = np.eye(4)
        mat[:3, :3] = m_frame_from_stand.T        # columns: the frame's axes in stand axes
        mat[:3, 3] = center
        from vtkmodules.vtkCommonMath import vtkMatrix4x4
        vm = vtkMatrix4x4()
        vm.DeepCopy(mat.ravel())
        self._actors[name][1].SetUserMatrix(vm)

    def _set_lines(self, name, segs) -> None:
        self._set_points(name, [q for sg in segs for q in sg])

    def _set_points(self, name, pts) -> None:
        """The points (or the segments' ends, in pairs) of a mesh :meth:`_points` (or
        :meth:`_lines`) made; set only when they changed."""
        mesh, actor = self._actors[name]
        if not len(pts):
            actor.SetVisibility(False)
            return
        pts = np.array(pts, float)
        last = self._last_pts.get(name)
        if last is None or last.shape != pts.shape or not np.array_equal(last, pts):
            mesh.set(pts)                    # same actor, new points
            self._last_pts[name] = pts
        actor.SetVisibility(True)

    def _axes(self, name, origin, m, length):
        for i in range(3):
            tip = origin + length * m[i]
            self._set_lines(f"{name}-{i}", [(origin, tip)])
            self._texts[f"{name}-{i}"].GetPositionCoordinate().SetValue(
                *(origin + (length + 0.03) * m[i]))

    def _label(self, name, at, text=None):
        t = self._texts[name]
        t.GetPositionCoordinate().SetValue(*at)
        if text is not None:
            t.SetInput(text)

    def apply(self, snap: Snapshot) -> None:
        s: StandState = snap.payload
        st, k = self.stand, s.k
        trk = np.asarray(st["tracker"], float)
        m_int = self._m_int(s.attitudes)
        m_cube = s.attitudes.get(st.get("cube_frame", "st1.cube"))
        self._pose("tracker", trk, m_int)
        self._pose("lens", trk, m_int)
        self._axes("int-axes", trk, m_int, 0.42)
        self._label("tracker-label", trk + m_int.T @ (0.09, 0.0, -0.12))
        # the instrument cube: its misalignment to the internal frame exaggerated k times
        cpos = np.asarray(st["cube"], float)
        m_cube_disp = exaggerate(m_cube @ m_int.T, k) @ m_int if m_cube is not None else m_int
        self._pose("cube", cpos, m_cube_disp)
        self._axes("cube-axes", cpos, m_cube_disp, 0.2)
        self._label("cube-label", cpos + (0.04, 0.0, -0.05))
        mb = s.attitudes.get(st.get("bracket_frame"))
        mb = np.asarray(st["bracket_from_stand"] if mb is None else mb, float)
        bpos = np.asarray(st["bracket"], float)
        self._pose("bracket-cube", bpos, mb)
        self._axes("bracket-axes", bpos, mb, 0.15)
        self._label("bracket-label", bpos + (0.05, 0.0, -0.06))
        # the detector above the tracker, in its internal axes
        c, u, w, mpd = self.detector(s.attitudes)
        normal = _cross(u, w)
        m_det = np.array([u, w, normal])
        self._pose("detector", c, m_det)
        h = DETECTOR_SIDE_M / 2
        corners = [c + h * (a * u + b * w) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        self._set_lines("detector-edge", list(zip(corners, corners[1:] + corners[:1],
                                                  strict=True)))
        self._set_lines("detector-stem", [(trk + (0, 0, 0.05), c - h * w)])
        self._label("detector-label", c + h * w + (0.0, 0.0, 0.03))
        front = 0.004 * normal                # a hair in front of the detector's face
        gain = k * RESIDUAL_GAIN
        theos = st["theodolites"]
        t3 = np.asarray(theos[st.get("projection", "T3")]["position"], float)
        reach = float(np.linalg.norm(trk - t3))
        rays, meas, pred, resid = [], [], [], []
        for sp in s.stars:
            if sp.beam_stand is None:        # no solution yet: nothing known to draw
                continue
            rays.append((t3, t3 + np.asarray(sp.beam_stand) * reach))
            if sp.predicted is None:
                continue
            px, py = fov_coords(sp.predicted)
            mx, my = fov_coords(sp.measured)
            p0 = c + front + mpd * (px * u + py * w)
            p1 = p0 + mpd * gain * ((mx - px) * u + (my - py) * w)
            pred.append(p0)
            meas.append(p1)
            resid += _arrow(p0, p1, normal)
        self._set_lines("rays", rays)
        self._set_points("pred", pred)
        self._set_points("meas", meas)
        self._set_lines("resid", resid)
        arcsec, length = self.residual_scale_for(k, mpd)
        s0 = c + front + (-h + 0.02) * u + (-h + 0.025) * w
        self._set_lines("scale", [(s0, s0 + length * u), (s0 - 0.008 * w, s0 + 0.008 * w),
                                  (s0 + length * u - 0.008 * w, s0 + length * u + 0.008 * w)])
        self._label("scale-label", s0 + (length + 0.01) * u, f'{arcsec:g}"')
        # the reading being taken: its line of sight
        sight = []
        step = s.step
        if step is not None and step.device in theos:
            a = np.asarray(theos[step.device]["position"], float)
            if step.kind == "sighting" and step.target in theos:
                sight = [(a, np.asarray(theos[step.target]["position"], float))]
            elif step.kind == "autocollimation":
                cp = self._cube_pos(step.frame)
                m_face = m_cube_disp if cp is cpos or np.array_equal(cp, cpos) else mb
                sight = [(a, cp + 0.025 * _face_normal(step.face, m_face))]
        self._set_lines("sight", sight)

    @staticmethod
    def residual_scale_for(k: float, mpd: float) -> tuple[float, float]:
        """(arcsec, metres) of the scale bar at exaggeration ``k``, ``mpd`` m per degree."""
        gain = k * RESIDUAL_GAIN
        arcsec = nice_arcsec(0.25 * DETECTOR_SIDE_M / mpd * 3600.0 / gain)
        return arcsec, arcsec * gain / 3600.0 * mpd


class _Cells:
    """A ``vtkPolyData`` of points (``size`` 1: vertices) or of segments (``size`` 2: each
    two consecutive points a line), its points replaced in place by :meth:`set`. Plain VTK:
    this runs on the render thread holding the GIL, and pyvista's wrappers made a mesh's
    update cost ~1 ms of Python (``copy_from`` of a new mesh), the view's ~15 ms a render."""

    def __init__(self, size: int):
        from vtkmodules.vtkCommonCore import vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        self.size = size
        self.data = vtkPolyData()
        self.points = vtkPoints()
        self.points.SetDataTypeToDouble()
        self.cells = vtkCellArray()
        self.data.SetPoints(self.points)
        if size == 1:
            self.data.SetVerts(self.cells)
        else:
            self.data.SetLines(self.cells)
        self.n = 0

    def set(self, pts: np.ndarray) -> None:
        from vtkmodules.util.numpy_support import numpy_to_vtkIdTypeArray, vtk_to_numpy
        n = len(pts)
        if n != self.n:
            self.points.SetNumberOfPoints(n)
            self.cells.SetData(self.size, numpy_to_vtkIdTypeArray(np.arange(n), deep=True))
            self.data.DeleteCells()          # the cell map GetCell uses is built anew
            self.n = n
        vtk_to_numpy(self.points.GetData())[:] = pts
        self.points.Modified()
        self.data.Modified()


def _face_normal(face: str, m: np.ndarray) -> np.ndarray:
    """The outward normal (world) of a cube face named like ``-X`` in the frame ``m``."""
    f = (face or "+Z").strip().upper()
    sign = -1.0 if f.startswith("-") else 1.0
    axis = "XYZ".index(f[-1]) if f[-1] in "XYZ" else 2
    return sign * m[axis]


def _cross(a, b) -> np.ndarray:
    """``a x b`` of two 3-vectors (numpy's cross is slow for one pair, and this runs on the
    render thread holding the GIL)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _arrow(p0, p1, normal) -> list:
    """Segments of an arrow from ``p0`` to ``p1`` with a head in the plane of ``normal``."""
    d = np.asarray(p1) - np.asarray(p0)
    n = math.sqrt(float(d @ d))
    if n < 1e-6:
        return []
    d /= n
    side = _cross(normal, d)
    head = min(0.35 * n, 0.012)
    return [(p0, p1), (p1, p1 - head * d + 0.5 * head * side),
            (p1, p1 - head * d - 0.5 * head * side)]
