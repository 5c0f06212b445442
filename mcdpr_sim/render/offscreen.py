"""Off-screen rendering of a simulation: MP4 videos and PNG stills.

What a frame shows
------------------
The model's own geometry (floor, bases with their masts and feet, platform), the
cables coloured by tension (``TENSION_CMAP`` over the run's tension scale, see
``tension_scale``) and drawn ``CABLE_PX`` px wide; a slack cable (tau below its tau_min)
(or at 0 N) is grey, thin and dashed. Labels name each cable with its tension and each base. The
planned platform path (``RenderLog.planned_path``) is a green line; the feet's normal
forces (``RenderLog.foot_force``, optional) are upward arrows, so a lifted foot shows as
a missing arrow. The overlay gives the time, the capacity margin mu and the twist margin
nu at the measured state, a tension colour bar with its scale and, while events are
active, a red banner at the bottom with one line per event (wrapped, never cut). Frames
narrower than ``COMPACT_WIDTH`` get shorter overlay texts, narrower than ``LABELS_MIN_WIDTH``
no labels. Stills draw the scene's sky; videos do not (``SKYBOX_IN_VIDEOS``).

Camera ``"fit"`` (the default) is a free camera looking along MuJoCo +y (the paper's
picture: x right, y up) whose distance and centre frame everything the run covers (the
bases over their whole motion, masts, platform and path) inside the part of the frame
the overlay leaves free (``FIT_MARGINS``): the robot spans most of the frame width. Any
model camera (``overview``, ``platform_track``) can be named instead.

Input: ``RenderLog`` (frozen dataclass of arrays on the log's time grid). The video
is subsampled to ``fps``: frame k shows time ``t0 + k / fps`` (k = 0 .. floor((t_end -
t0) fps)), using the log sample nearest in time (no interpolation). An event at
time t_e is active on the frames in [t_e, t_e + max(event_hold, 1 / fps)), so every
event shows on at least one frame.

GL backends and processes
-------------------------
MuJoCo renders off-screen through an OpenGL context: ``egl`` (Mesa's EGL, needs the
system packages ``libegl1 libegl-mesa0 libgl1-mesa-dri``) or ``osmesa`` (software,
needs ``libosmesa6``). The backend is chosen, in this order, by the ``backend``
argument, by ``$MUJOCO_GL`` when it is ``egl`` or ``osmesa`` (other values, such as
``glfw`` for the interactive viewer, are ignored here), else ``auto``: egl, then
osmesa if egl cannot start. An explicit choice is never replaced by another.

A process can bind OpenGL (PyOpenGL's platform, fixed at its first use) to one
backend only, and ``import mujoco`` alone does not bind it. So this module does not
use ``mujoco.GLContext`` (chosen from ``MUJOCO_GL`` when mujoco was imported) but
creates the ``mujoco.egl`` or ``mujoco.osmesa`` context itself, and decides per call:

- in this process, when its OpenGL is not bound yet or is bound to the requested
  backend (``process_backend``);
- otherwise in a child process (``python -m mcdpr_sim.render.offscreen --worker``) whose
  ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` are set to the backend before it imports
  mujoco. This is also how ``auto`` falls back to osmesa after egl failed in this
  process, and how one process renders with both backends (tests, benchmark).
  ``isolate=True`` always uses a child; ``isolate=False`` never does (and raises
  ``RenderBackendError`` where a child would be needed).

When no candidate works, ``RenderBackendError`` names the missing system packages
and the apt-get command (``gl.SYSTEM_PACKAGES``).

Public API: ``RenderLog``, ``OverlayEvent``, ``RenderResult``, ``RenderBackendError``,
``render_video``, ``render_still``, ``render_frames``, ``render_segmentation``, ``tension_scale``,
``tension_rgba``, ``parse_size``, ``resolve_backends``,
``process_backend``, ``probe_backend``, ``require_libraries``, ``BACKENDS`` (system packages: ``gl.SYSTEM_PACKAGES``).
"""

from __future__ import annotations

import json
import math
import os
import pickle
import subprocess
import sys
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from mcdpr_sim.jsonio import default_mode
from mcdpr_sim.mjcf import frames, model_index
from mcdpr_sim.render.gl import BACKENDS, install_hint, missing_libraries
from mcdpr_sim.robot import Robot

# --------------------------------------------------------------------------- constants

#: Colormap (matplotlib name) of the cable tension over the run's tension scale
#: (``tension_scale``); only its ``TENSION_CMAP_RANGE`` is used so that the low end stays
#: visible on the scene.
TENSION_CMAP = "plasma"
TENSION_CMAP_RANGE = (0.12, 1.0)
SLACK_RGBA = (0.6, 0.6, 0.6, 1.0)
#: A cable is drawn slack when tau < tau_min - SLACK_TOL (N), or when it pulls no more than
#: SLACK_ZERO (N): a cable at 0 N holds nothing, even where its tau_min is 0.
SLACK_TOL = 1e-6
SLACK_ZERO = 1e-3
#: Drawn cable width (px) of a taut and of a slack cable, whatever the camera distance; a slack
#: cable is drawn as SLACK_DASHES dashes (filling SLACK_DASH_FILL of its length).
CABLE_PX = 6.0
SLACK_PX = 2.5
SLACK_DASHES = 14
SLACK_DASH_FILL = 0.5
#: Legacy fixed cable radius (m); the radius is now CABLE_PX at the frame's scale.
CABLE_DRAW_RADIUS = 0.012
#: Where a cable's label sits, as a fraction of its length from the exit.
CABLE_LABEL_AT = 0.3
PATH_RGBA = (0.3, 0.95, 0.45, 1.0)
#: The path is drawn as GL lines (a capsule per segment costs ~0.1 ms each on llvmpipe);
#: PATH_WIDTH is the line width in px.
PATH_GEOM = mujoco.mjtGeom.mjGEOM_LINE
PATH_WIDTH = 3.0
#: The path is drawn this far behind the cables' plane (MuJoCo +y, away from the camera), m.
PATH_DEPTH = 0.06
#: At most this many segments of the planned path are drawn (the path is subsampled).
MAX_PATH_SEGMENTS = 200
#: Foot-force arrows: length (m) per N of normal force is FOOT_ARROW_M_PER_WEIGHT per base weight.
FOOT_ARROW_RGBA = (0.2, 0.85, 1.0, 1.0)
FOOT_ARROW_M_PER_WEIGHT = 1.0
#: The carried object: a box of PAYLOAD_SIDE_M hung PAYLOAD_DROP_M below the platform's centre.
PAYLOAD_RGBA = (0.95, 0.65, 0.15, 1.0)
PAYLOAD_SIDE_M = 0.12
PAYLOAD_DROP_M = 0.2
BANNER_RGBA = (0.85, 0.05, 0.05, 0.9)
#: Minimum height of the event banner at the bottom of the frame, fraction of the frame height
#: (it grows by a line per further event).
BANNER_FRACTION = 0.12
#: The banner never covers more than this fraction of the frame (further lines are counted).
BANNER_MAX_FRACTION = 0.4
#: Default time (s) an event stays on screen.
EVENT_HOLD = 0.5
#: Multisample anti-aliasing samples of the off-screen buffer. 0: llvmpipe (CPU) renders
#: about 2x faster without it (measured with benchmarks/bench_render.py).
DEFAULT_MSAA = 0
#: The scene's sky (a gradient skybox) is drawn in stills only: on llvmpipe (CPU) it costs about a
#: third of a frame (41 against 60 frames/s at 640x480, measured with labels on); videos keep the
#: black background, like the multisampling stills get and videos do not.
SKYBOX_IN_VIDEOS = False
#: Frames narrower than this (px) get the short overlay texts; narrower than LABELS_MIN_WIDTH, no
#: cable and base labels (they would cover the robot).
COMPACT_WIDTH = 560
LABELS_MIN_WIDTH = 400
#: The default camera: fitted to the run (module docstring).
FIT_CAMERA = "fit"
#: Fractions of the frame the fitted robot keeps free: left, right, top (overlay text), bottom (banner).
FIT_MARGINS = (0.03, 0.03, 0.22, 0.13)
#: At most this many log samples are posed to find what the run covers (camera fit, scale).
FIT_SAMPLES = 60


def parse_size(text: str) -> tuple[int, int]:
    """``'640x480'`` -> (640, 480); raises ValueError unless two even whole numbers >= 16 px."""
    import re
    m = re.fullmatch(r"\s*([0-9]+)\s*[xX]\s*([0-9]+)\s*", str(text))
    if not m:
        raise ValueError(f"size {text!r}: expected WIDTHxHEIGHT in px, e.g. 1280x720")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 16 or h < 16 or w % 2 or h % 2 or w > 7680 or h > 4320:
        raise ValueError(f"size {text!r}: give even sizes from 16 to 7680x4320 px (H.264 yuv420p), e.g. 1280x720")
    return w, h


class RenderBackendError(RuntimeError):
    """No usable off-screen GL backend; the message names the system packages to install."""


class _BackendUnavailable(Exception):
    """One backend could not start (internal; collected into RenderBackendError)."""


def _unavailable_message(backend: str, detail: str) -> str:
    what = {"egl": "EGL (libEGL with Mesa's EGL vendor and DRI drivers)",
            "osmesa": "OSMesa (libOSMesa)"}[backend]
    detail = " ".join(detail.split())          # one line, whatever the library printed
    return (f"{backend}: {what} not usable: {detail or 'unknown error'}; "
            f"fix: {install_hint(backend)} (Debian/Ubuntu)")


# --------------------------------------------------------------------------- input


@dataclass(frozen=True)
class OverlayEvent:
    """A simulation event: time (s), kind (e.g. ``"tipping"``, ``"slack"``), label (free text)."""

    time: float
    kind: str
    label: str = ""


def _ro(a, dtype=float) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class RenderLog:
    """What a video shows, on the log's time grid of T samples.

    time (T,) s, strictly increasing; qpos (T, nq) MuJoCo qpos; tensions (T, q) N in
    cable order; mu (T,) capacity margin (paper Eq. 23, NaN shown as n/a); nu (T,)
    twist margin (NaN shown as n/a); events: sequence of ``OverlayEvent`` or (time s, kind,
    label) tuples; planned_path (K, 2) paper-frame platform xy in m (K may be 0);
    foot_force (T, F) N normal force of each foot in ``model_index(...).foot_geom`` order
    (F may be 0: no arrows); payload (T,) kg the object the platform carries (0: none; an
    object picked during the run is drawn waiting where it is picked up until then). Arrays
    are copied and made read-only.
    """

    time: np.ndarray
    qpos: np.ndarray
    tensions: np.ndarray
    mu: np.ndarray
    nu: np.ndarray
    events: tuple[OverlayEvent, ...] = ()
    planned_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    foot_force: np.ndarray | None = None
    payload: np.ndarray | None = None

    def __post_init__(self):
        t = _ro(self.time)
        T = t.shape[0] if t.ndim == 1 else -1
        if t.ndim != 1 or T < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError(f"RenderLog.time: expected a strictly increasing finite (T,) array in s, "
                             f"got shape {t.shape}")
        object.__setattr__(self, "time", t)
        for name, ndim in (("qpos", 2), ("tensions", 2), ("mu", 1), ("nu", 1)):
            a = _ro(getattr(self, name))
            if a.ndim != ndim or a.shape[0] != T:
                want = "(T, n)" if ndim == 2 else "(T,)"
                raise ValueError(f"RenderLog.{name}: expected shape {want} with T = {T} samples, got {a.shape}")
            object.__setattr__(self, name, a)
        if not np.all(np.isfinite(self.qpos)):
            raise ValueError("RenderLog.qpos: contains NaN or inf")
        path = _ro(self.planned_path).reshape(-1, 2) if np.size(self.planned_path) else np.zeros((0, 2))
        path.setflags(write=False)
        object.__setattr__(self, "planned_path", path)
        ff = np.zeros((T, 0)) if self.foot_force is None or np.size(self.foot_force) == 0 else _ro(self.foot_force)
        if ff.ndim != 2 or ff.shape[0] != T:
            raise ValueError(f"RenderLog.foot_force: expected shape (T, F) with T = {T} samples, got {ff.shape}")
        ff = np.where(np.isfinite(ff), ff, 0.0)
        ff.setflags(write=False)
        object.__setattr__(self, "foot_force", ff)
        pl = np.zeros(T) if self.payload is None or np.size(self.payload) == 0 else _ro(self.payload)
        if pl.shape != (T,):
            raise ValueError(f"RenderLog.payload: expected shape (T,) = ({T},) kg, got {pl.shape}")
        pl = np.where(np.isfinite(pl) & (pl > 0), pl, 0.0)
        pl.setflags(write=False)
        object.__setattr__(self, "payload", pl)
        ev = tuple(e if isinstance(e, OverlayEvent) else
                   OverlayEvent(float(e[0]), str(e[1]), str(e[2]) if len(e) > 2 else "")
                   for e in self.events)
        object.__setattr__(self, "events", ev)

    @property
    def duration(self) -> float:
        """t_end - t0 in s."""
        return float(self.time[-1] - self.time[0])

    def frame_times(self, fps: float) -> np.ndarray:
        """Video frame times (n,) s: t0 + k / fps for k = 0 .. floor(duration fps)."""
        n = int(math.floor(self.duration * fps + 1e-9)) + 1
        return self.time[0] + np.arange(n) / float(fps)

    def sample_index(self, times: np.ndarray) -> np.ndarray:
        """Index (n,) of the log sample nearest to each time (n,) s."""
        times = np.asarray(times, float)
        i = np.clip(np.searchsorted(self.time, times), 1, len(self.time) - 1) if len(self.time) > 1 \
            else np.zeros(times.shape, int)
        if len(self.time) == 1:
            return i
        left = self.time[i - 1]
        return np.where(times - left <= self.time[i] - times, i - 1, i)

    def active_events(self, t: float, hold: float) -> list[OverlayEvent]:
        """Events with t_e <= t < t_e + hold."""
        return [e for e in self.events if e.time <= t + 1e-12 and t < e.time + hold - 1e-12]


@dataclass(frozen=True)
class RenderResult:
    """What a render call produced: out path, backend used, frame count and size,
    fps, seconds spent producing the frames (GL render, overlay, read-back and
    encoding; not the start-up) and whether a child process rendered them."""

    path: str | None
    backend: str
    n_frames: int
    width: int
    height: int
    fps: float
    render_s: float
    in_subprocess: bool

    @property
    def frames_per_second(self) -> float:
        return self.n_frames / self.render_s if self.render_s > 0 else float("inf")


# --------------------------------------------------------------------------- backends


def resolve_backends(backend: str | None = None) -> tuple[str, ...]:
    """The backends to try, in order: (backend,), ($MUJOCO_GL,) or ('egl', 'osmesa').

    ``backend`` may be ``'egl'``, ``'osmesa'``, ``'auto'`` or None (environment, then auto).
    """
    if backend is not None:
        b = str(backend).lower().strip()
        if b == "auto":
            return BACKENDS
        if b not in BACKENDS:
            raise ValueError(f"backend {backend!r} is not an off-screen GL backend; "
                             f"use one of {BACKENDS}, 'auto' or None")
        return (b,)
    env = os.environ.get("MUJOCO_GL", "").lower().strip()
    return (env,) if env in BACKENDS else BACKENDS


def process_backend() -> str | None:
    """The GL platform this process's PyOpenGL is bound to (``'egl'``, ``'osmesa'``,
    another platform's lower-case name such as ``'linux'`` or ``'glx'``), or None while unbound.

    Read from the platform plugin PyOpenGL marked as loaded (``PlatformPlugin.loaded``,
    in PyOpenGL 3.1 and 4.x alike), not from the platform's class: PyOpenGL 4.0 uses one
    ``LinuxPlatform`` class for egl, glx and wayland alike.
    """
    plat = sys.modules.get("OpenGL.platform")
    if plat is None or getattr(plat, "PLATFORM", None) is None:
        return None
    try:
        from OpenGL.plugins import PlatformPlugin
        loaded = [p.name.lower() for p in PlatformPlugin.registry if getattr(p, "loaded", False)]
    except (ImportError, AttributeError):   # a PyOpenGL without the plugin registry
        loaded = []
    if loaded:
        return loaded[0]
    name = type(plat.PLATFORM).__name__.lower()
    for b in BACKENDS:
        if name.startswith(b):
            return b
    return name.replace("platform", "") or "unknown"


#: Backends that failed to start in this process (PyOpenGL is bound: no retry here).
_FAILED_HERE: dict[str, str] = {}


def _make_context(backend: str, width: int, height: int):
    """A current GL context of ``backend`` in this process (raises _BackendUnavailable)."""
    if backend in _FAILED_HERE:
        raise _BackendUnavailable(_FAILED_HERE[backend])
    bound = process_backend()
    if bound not in (None, backend):
        raise _BackendUnavailable(f"{backend}: this process's OpenGL is already bound to {bound!r}")
    os.environ["PYOPENGL_PLATFORM"] = backend   # read by PyOpenGL at its first import
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.osmesa import GLContext
        ctx = _safe_context(GLContext)(width, height)
        ctx.make_current()
    except Exception as exc:   # ImportError, OSError (dlopen), RuntimeError, GL errors
        missing = missing_libraries(backend)
        detail = (f"{' and '.join(missing)} not found" if missing else
                  "the libraries load but no context could be made") + f" ({type(exc).__name__}: {exc})"
        msg = _unavailable_message(backend, detail)
        _FAILED_HERE[backend] = msg
        raise _BackendUnavailable(msg) from exc
    return ctx


def _safe_context(cls):
    """``cls`` (mujoco's egl / osmesa GLContext) whose failed ``__init__`` leaves nothing to free.

    mujoco.osmesa's GLContext sets ``_context`` only once the context is made; when that
    fails its ``__del__`` -> ``free()`` raises AttributeError, which Python prints as an
    "Exception ignored in ... __del__" traceback on stderr. Setting ``_context = None``
    first makes ``free()`` a no-op on a context that was never made.
    """
    class SafeGLContext(cls):
        def __init__(self, *args, **kwargs):
            self._context = None
            super().__init__(*args, **kwargs)
    return SafeGLContext


def require_libraries(backend: str | None = None) -> None:
    """Raise RenderBackendError (one line, with the apt-get fix) when every candidate backend
    (``resolve_backends(backend)``) misses a system library.

    Cheap (``ctypes`` loads, no context, no child process): callers run it before minutes of
    work whose output they would render. A backend whose libraries load may still fail to
    make a context; that is only known when rendering (or from ``probe_backend``).
    """
    reasons = []
    for b in resolve_backends(backend):
        missing = missing_libraries(b)
        if not missing:
            return
        reasons.append(_unavailable_message(b, f"{' and '.join(missing)} not found"))
    raise RenderBackendError("no off-screen OpenGL backend can start here: " + "; ".join(reasons))


def probe_backend(backend: str, *, isolate: bool = True) -> str | None:
    """None when ``backend`` can render here, else the reason (with the fix).

    ``isolate=True`` probes in a child process, leaving this process's OpenGL unbound.
    """
    (backend,) = resolve_backends(backend)
    if isolate:
        code = ("import sys; from mcdpr_sim.render import offscreen as r\n"
                "try:\n    c = r._make_context(sys.argv[1], 16, 16); c.free()\n"
                "except r._BackendUnavailable as e:\n    print(e); sys.exit(3)\n")
        p = subprocess.run([sys.executable, "-c", code, backend], env=_child_env(backend),
                           capture_output=True, text=True)
        if p.returncode == 0:
            return None
        return p.stdout.strip() or _unavailable_message(backend, p.stderr.strip()[-500:])
    try:
        _make_context(backend, 16, 16).free()
    except _BackendUnavailable as exc:
        return str(exc)
    return None


def _child_env(backend: str) -> dict:
    # MUJOCO_GL=disable: the child's ``import mujoco`` loads no GL at all (with
    # MUJOCO_GL=egl|osmesa and the library missing, mujoco's import itself fails with an
    # AttributeError from PyOpenGL); _make_context then loads the chosen backend.
    env = dict(os.environ)
    env["MUJOCO_GL"] = "disable"
    env["PYOPENGL_PLATFORM"] = backend
    env["MCDPR_RENDER_BACKEND"] = backend
    root = str(Path(__file__).resolve().parents[2])   # the folder holding mcdpr_sim/
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


# --------------------------------------------------------------------------- drawing


def _tension_lut(n: int = 256) -> np.ndarray:
    from matplotlib import colormaps
    lo, hi = TENSION_CMAP_RANGE
    return np.asarray(colormaps[TENSION_CMAP](np.linspace(lo, hi, n)), np.float32)


def _nice_ceil(x: float) -> float:
    """The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k that is >= x (x > 0)."""
    k = 10.0 ** math.floor(math.log10(x))
    for m in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        if m * k >= x * (1 - 1e-12):
            return m * k
    return 10.0 * k                                               # pragma: no cover


def tension_scale(tau_min, tau_max, tensions=None) -> tuple[float, float]:
    """The colour scale (lo, hi) in N of a run's cables.

    lo is the smallest tau_min; hi is the largest tension the run reaches, rounded up to a
    round number (``_nice_ceil``) and never above the largest tau_max. A robot whose
    tau_max is far above what a run needs (200 N for 30 N of tension) would otherwise show
    every cable in the same colour. Without tensions (or when every cable stays at tau_min),
    the robot's whole range [min tau_min, max tau_max].
    """
    lo, top = float(np.min(tau_min)), float(np.max(tau_max))
    t = np.asarray([] if tensions is None else tensions, float).ravel()
    t = t[np.isfinite(t)]
    if t.size == 0 or t.max() <= lo + 1e-9:
        return lo, top
    return lo, min(lo + _nice_ceil(float(t.max()) - lo), top)


def tension_rgba(tau: np.ndarray, tau_min: np.ndarray, tau_max: np.ndarray,
                 lut: np.ndarray | None = None, scale: tuple[float, float] | None = None) -> np.ndarray:
    """Cable colours (..., q, 4) of tensions (..., q) N: the colormap over ``scale`` (lo, hi) N
    (default: each cable's [tau_min, tau_max]), ``SLACK_RGBA`` grey when slack (tau < tau_min)."""
    lut = _tension_lut() if lut is None else lut
    tau = np.asarray(tau, float)
    lo, hi = (np.asarray(tau_min, float), np.asarray(tau_max, float)) if scale is None else scale
    span = np.maximum(np.asarray(hi, float) - lo, 1e-12)
    s = np.clip(np.nan_to_num((tau - lo) / span), 0.0, 1.0)
    rgba = lut[np.round(s * (len(lut) - 1)).astype(int)]
    return np.where(is_slack(tau, tau_min)[..., None], np.asarray(SLACK_RGBA, np.float32), rgba)


def is_slack(tau, tau_min) -> np.ndarray:
    """True where a cable is drawn slack: tau (..., q) N below its tau_min (q,) by SLACK_TOL, or at
    most SLACK_ZERO (no pull)."""
    tau = np.asarray(tau, float)
    return (tau < np.asarray(tau_min, float) - SLACK_TOL) | (tau <= SLACK_ZERO)


def _fmt(x: float, unit: str = "") -> str:
    return "n/a" if not np.isfinite(x) else f"{x:+.3f}{unit}"


def text_width(text: str, char_w) -> float:
    """Width in px of ``text`` in a font of per-character widths ``char_w`` (px, indexed by code;
    other characters count as an 'm')."""
    n = len(char_w)
    return float(sum(char_w[ord(ch)] if ord(ch) < n else char_w[ord("m")] for ch in text))


def wrap_text(text: str, width_px: float, char_w) -> list[str]:
    """``text`` split at spaces into lines no wider than ``width_px`` (a longer word is cut);
    nothing is dropped: joining the lines with spaces (or nothing, at a cut) gives ``text`` back."""
    lines, cur = [], ""
    for word in text.split(" "):
        cand = word if not cur else f"{cur} {word}"
        if text_width(cand, char_w) <= width_px or not cur:
            cur = cand
        else:
            lines.append(cur)
            cur = word
        while text_width(cur, char_w) > width_px and len(cur) > 1:
            k = len(cur) - 1
            while k > 1 and text_width(cur[:k], char_w) > width_px:
                k -= 1
            lines.append(cur[:k])
            cur = cur[k:]
    lines.append(cur)
    return lines


_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def run_extent(model: mujoco.MjModel, log: RenderLog) -> np.ndarray:
    """Box [[x0, y0, z0], [x1, y1, z1]] (MuJoCo frame, m) holding every robot geom, site and the
    planned path over the run (the floor and other world geoms left out), from at most
    FIT_SAMPLES log samples."""
    d = mujoco.MjData(model)
    T = len(log.time)
    sel = np.unique(np.linspace(0, T - 1, min(T, FIT_SAMPLES)).round().astype(int))
    g = np.flatnonzero(model.geom_bodyid != 0)
    c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    local = c[:, None, :] + h[:, None, :] * _CORNERS[None]          # (G, 8, 3)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i in sel:
        d.qpos[:] = log.qpos[i]
        mujoco.mj_kinematics(model, d)
        R = d.geom_xmat[g].reshape(-1, 3, 3)
        pts = d.geom_xpos[g][:, None, :] + np.einsum("gij,gkj->gki", R, local)
        pts = np.concatenate([pts.reshape(-1, 3), d.site_xpos], 0) if model.nsite else pts.reshape(-1, 3)
        lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
    if len(log.planned_path):
        pp = frames.point_to_mj(log.planned_path)
        lo, hi = np.minimum(lo, pp.min(0)), np.maximum(hi, pp.max(0))
    return np.stack([lo, hi])


def fit_camera(model: mujoco.MjModel, log: RenderLog, width: int, height: int,
               margins: tuple[float, float, float, float] = FIT_MARGINS) -> tuple[mujoco.MjvCamera, float]:
    """The free camera framing the run (``run_extent``) inside the frame less ``margins``
    (left, right, top, bottom fractions), looking along MuJoCo +y; and the scale (m per px) at
    the robot's nearest plane."""
    (x0, y0, z0), (x1, _, z1) = run_extent(model, log)
    ml, mr, mt, mb = margins
    tv = math.tan(math.radians(float(model.vis.global_.fovy)) / 2.0)
    aspect = width / height
    D = max((x1 - x0) / ((1 - ml - mr) * 2 * tv * aspect), (z1 - z0) / ((1 - mt - mb) * 2 * tv), 0.3)
    h_vis = 2 * D * tv
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [0.5 * (x0 + x1) - 0.5 * (ml - mr) * h_vis * aspect, y0,
                     0.5 * (z0 + z1) - 0.5 * (mb - mt) * h_vis]
    cam.distance, cam.azimuth, cam.elevation = D, 90.0, 0.0
    return cam, h_vis * aspect / width


class _FrameRenderer:
    """Renders frames of one (model, log) with a current GL context (internal)."""

    def __init__(self, robot: Robot, model: mujoco.MjModel, log: RenderLog, camera: str,
                 width: int, height: int, msaa: int, event_hold: float, fps: float, labels: bool = True,
                 skybox: bool = True):
        self.robot, self.model, self.log, self.w, self.h = robot, model, log, width, height
        self.idx = model_index(model, robot)
        a = robot.arrays
        self.tau_min, self.tau_max = a.tau_min, a.tau_max
        self.scale = tension_scale(a.tau_min, a.tau_max, log.tensions)
        self.lut = _tension_lut()
        self.hold = max(event_hold, 1.0 / fps)
        self.labels = labels and width >= LABELS_MIN_WIDTH
        self.compact = width < COMPACT_WIDTH
        self.data = mujoco.MjData(model)
        self.cable_of_tendon = {int(t): i for i, t in enumerate(self.idx.tendon)}
        # Off-screen buffer size and samples are read when the MjrContext is made.
        vis = model.vis
        saved = (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples)
        vis.global_.offwidth, vis.global_.offheight = max(width, saved[0]), max(height, saved[1])
        vis.quality.offsamples = msaa
        try:
            scale = mujoco.mjtFontScale.mjFONTSCALE_100 if height < 400 else (
                mujoco.mjtFontScale.mjFONTSCALE_150 if height < 800 else mujoco.mjtFontScale.mjFONTSCALE_200)
            self.con = mujoco.MjrContext(model, scale)
        finally:
            vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples = saved
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        path = log.planned_path
        if len(path) > MAX_PATH_SEGMENTS + 1:
            path = path[np.linspace(0, len(path) - 1, MAX_PATH_SEGMENTS + 1).round().astype(int)]
        p = frames.point_to_mj(path) if len(path) else np.zeros((0, 3))
        p[:, 1] = PATH_DEPTH
        keep = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9 if len(p) > 1 else np.zeros(0, bool)
        self.path_segments = [(a, b) for a, b, k in zip(p[:-1], p[1:], keep) if k]
        F = log.foot_force.shape[1] if log.foot_force.shape[1] == len(self.idx.foot_geom) else 0
        self.n_feet = F
        extra = model.ntendon * (SLACK_DASHES + 2) + robot.n_bases + F + len(p) + 2
        self.scene = mujoco.MjvScene(model, maxgeom=model.ngeom + extra + 64)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = int(bool(skybox))
        self.opt = mujoco.MjvOption()
        self.pert = mujoco.MjvPerturb()
        if camera == FIT_CAMERA:
            self.cam, self.mpp = fit_camera(model, log, width, height)
        else:
            self.cam = mujoco.MjvCamera()
            self.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            self.cam.fixedcamid = cid
            self.mpp = self._camera_scale(cid)
        self._path_rgba = np.asarray(PATH_RGBA, np.float32)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.rgb = np.zeros((height, width, 3), np.uint8)
        self._legend = self._legend_text()
        self.weight = np.array([b.mass * robot.gravity for b in robot.bases])
        self.chassis = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{b.name}_chassis") for b in robot.bases]
        self.char_w = np.asarray(self.con.charWidth, float)
        carried = np.flatnonzero(log.payload > 0)
        self.pick = int(carried[0]) if carried.size else -1     # first sample carrying the object
        self.pick_pos = None
        if self.pick >= 0:
            self.data.qpos[:] = log.qpos[self.pick]
            mujoco.mj_kinematics(model, self.data)
            self.pick_pos = self.data.xpos[self.idx.platform_body].copy()

    def _camera_scale(self, cid: int) -> float:
        """m per px at the platform's first position seen from model camera ``cid``."""
        d = self.data
        d.qpos[:] = self.log.qpos[0]
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        dist = float(np.linalg.norm(d.cam_xpos[cid] - d.xpos[self.idx.platform_body]))
        tv = math.tan(math.radians(float(self.model.cam_fovy[cid])) / 2.0)
        return 2 * dist * tv * (self.w / self.h) / self.w

    def _legend_text(self) -> str:
        lo, hi = self.scale
        top = float(np.max(self.tau_max))
        limit = "" if abs(hi - top) < 1e-9 else f" (limit {top:g})"
        if self.compact:
            return f"{lo:g}..{hi:g} N\nslack: dashed"
        return f"tension {lo:g}..{hi:g} N{limit}\ngrey dashed: slack"

    # ---- extra geoms

    def _new_geom(self, kind, rgba, objtype=mujoco.mjtObj.mjOBJ_UNKNOWN, objid=-1):
        scn = self.scene
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        z3 = np.zeros(3)
        mujoco.mjv_initGeom(g, kind, z3, z3, np.eye(3).ravel(), np.asarray(rgba, np.float32))
        g.objtype, g.objid, g.segid = int(objtype), int(objid), scn.ngeom
        scn.ngeom += 1
        return g

    def _add_path(self):
        for a, b in self.path_segments:
            g = self._new_geom(PATH_GEOM, self._path_rgba)
            if g is None:
                break
            mujoco.mjv_connector(g, PATH_GEOM, PATH_WIDTH, a, b)

    def _label(self, pos, text):
        g = self._new_geom(mujoco.mjtGeom.mjGEOM_LABEL, (1.0, 1.0, 1.0, 1.0))
        if g is not None:
            g.pos[:] = pos
            g.label = text

    def _draw_cables(self, tau, labels: bool):
        rgba = tension_rgba(tau, self.tau_min, self.tau_max, self.lut, self.scale)
        slack = is_slack(tau, self.tau_min)
        r_taut, r_slack = 0.5 * CABLE_PX * self.mpp, 0.5 * SLACK_PX * self.mpp
        capsule = mujoco.mjtGeom.mjGEOM_CAPSULE
        dashes = []
        for k in range(self.scene.ngeom):
            g = self.scene.geoms[k]
            if g.objtype != mujoco.mjtObj.mjOBJ_TENDON or g.objid not in self.cable_of_tendon:
                continue
            c = self.cable_of_tendon[g.objid]
            g.rgba[:] = rgba[c]
            if not slack[c]:
                g.size[0] = g.size[1] = r_taut
                continue
            axis = np.asarray(g.mat).reshape(3, 3)[:, 2] * g.size[2]
            dashes.append((c, g.objid, np.asarray(g.pos) - axis, np.asarray(g.pos) + axis))
            g.size[0] = g.size[1] = 1e-6                     # hidden: drawn as dashes below
        for c, tid, a, b in dashes:
            n = SLACK_DASHES
            for j in range(n):
                g = self._new_geom(capsule, rgba[c], mujoco.mjtObj.mjOBJ_TENDON, tid)
                if g is None:
                    return
                s0, s1 = j / n, (j + SLACK_DASH_FILL) / n
                mujoco.mjv_connector(g, capsule, r_slack, a + s0 * (b - a), a + s1 * (b - a))
        if labels:
            d = self.data
            for c, cable in enumerate(self.robot.cables):
                ex, at = d.site_xpos[self.idx.exit_site[c]], d.site_xpos[self.idx.attach_site[c]]
                pos = ex + CABLE_LABEL_AT * (at - ex) + [0.0, -0.05, 0.0]
                text = f"{cable.name} {'slack' if slack[c] else f'{tau[c]:.0f} N'}"
                if ex[0] < at[0]:                 # a left base's cable: the text ends at the cable
                    pos[0] -= (self._text_px(text) + 4) * self.mpp
                self._label(pos, text)

    def _draw_bases(self, i, labels: bool):
        d, idx = self.data, self.idx
        if self.n_feet:
            arrow = mujoco.mjtGeom.mjGEOM_ARROW
            width = 0.5 * CABLE_PX * self.mpp
            for f in range(self.n_feet):
                n = float(self.log.foot_force[i, f])
                L = FOOT_ARROW_M_PER_WEIGHT * n / self.weight[idx.foot_base[f]]
                if L < 2 * width:
                    continue                                # unloaded (lifted) foot: no arrow
                p0 = d.geom_xpos[idx.foot_geom[f]].copy()
                p0[1] = -0.2                               # in front of the chassis (camera on -y)
                g = self._new_geom(arrow, FOOT_ARROW_RGBA)
                if g is None:
                    break
                mujoco.mjv_connector(g, arrow, width, p0, p0 + [0.0, 0.0, L])
        if labels:
            for j, b in enumerate(self.robot.bases):
                gid = self.chassis[j]
                if gid >= 0:
                    self._label(d.geom_xpos[gid] + [0.0, -0.2, 0.0], f"{b.name} ({b.role})")

    def _draw_payload(self, i, labels: bool):
        """The object: under the platform while carried, waiting at the pick-up point before."""
        if self.pick < 0:
            return
        if self.log.payload[i] > 0:
            pos, mass = self.data.xpos[self.idx.platform_body].copy(), float(self.log.payload[i])
        elif i < self.pick:
            pos, mass = self.pick_pos.copy(), float(self.log.payload[self.pick])
        else:
            return                                         # placed and released: gone from the scene
        pos[2] -= PAYLOAD_DROP_M
        g = self._new_geom(mujoco.mjtGeom.mjGEOM_BOX, PAYLOAD_RGBA)
        if g is None:
            return
        g.size[:] = 0.5 * PAYLOAD_SIDE_M
        g.pos[:] = pos
        if labels:
            self._label(pos + [0.5 * PAYLOAD_SIDE_M + 0.02, -0.1, -0.02], f"object {mass:g} kg")

    # ---- overlay

    def _text_px(self, text: str) -> float:
        return text_width(text, self.char_w)

    def banner_lines(self, events) -> list[str]:
        """The banner's lines: one (wrapped) per event, at most as many as half the frame holds."""
        lines = []
        for e in events:
            text = f"{e.kind.upper()}" + (f": {e.label}" if e.label else "") + f" @ {e.time:.2f} s"
            lines += wrap_text(text, self.w - 24, self.char_w)
        line_h = max(int(self.con.charHeight), 1)
        room = max(int(BANNER_MAX_FRACTION * self.h) // line_h - 1, 1)
        if len(lines) > room:
            lines = lines[:room - 1] + [f"... and {len(lines) - room + 1} more lines"]
        return lines

    def _overlay(self, t, i, events):
        con, rect, log = self.con, self.rect, self.log
        font = mujoco.mjtFont.mjFONT_NORMAL
        names = ("time\nmu (measured)\nnu (measured)" if self.compact else
                 "time\nmu at the measured state\nnu at the measured state")
        mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPLEFT, rect, names,
                           f"{t:.2f} s\n{_fmt(log.mu[i], ' N')}\n{_fmt(log.nu[i], ' m/s')}", con)
        # Tension colour bar, top right.
        bw, bh = int((0.16 if self.compact else 0.22) * self.w), max(6, int(0.025 * self.h))
        x0, y0 = self.w - bw - 10, self.h - bh - 10
        n = 24
        for k in range(n):
            c = self.lut[int(round(k / (n - 1) * (len(self.lut) - 1)))]
            mujoco.mjr_rectangle(mujoco.MjrRect(x0 + k * bw // n, y0, bw // n + 1, bh), *map(float, c[:3]), 1.0)
        mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPRIGHT, mujoco.MjrRect(0, 0, self.w, y0 - 2),
                           self._legend, "", con)
        if events:
            lines = self.banner_lines(events)
            line_h = int(con.charHeight)
            bh = max(int(BANNER_FRACTION * self.h), len(lines) * line_h + line_h // 2 + 8)
            mujoco.mjr_rectangle(mujoco.MjrRect(0, 0, self.w, bh), *BANNER_RGBA)
            mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_LEFT, mujoco.MjrRect(0, 0, self.w, bh),
                               "\n".join(lines), "", con)

    # ---- frames

    def _pose(self, t: float) -> int:
        i = int(self.log.sample_index(np.array([t]))[0])
        m, d = self.model, self.data
        d.qpos[:] = self.log.qpos[i]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mjv_updateScene(m, d, self.opt, self.pert, self.cam, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        return i

    def frame(self, t: float) -> np.ndarray:
        """The frame (H, W, 3) uint8 at time t (s), top row first."""
        i = self._pose(t)
        self._draw_cables(self.log.tensions[i], self.labels)
        self._draw_bases(i, self.labels)
        self._draw_payload(i, self.labels)
        self._add_path()
        mujoco.mjr_render(self.rect, self.scene, self.con)
        self._overlay(t, i, self.log.active_events(t, self.hold))
        mujoco.mjr_readPixels(self.rgb, None, self.rect, self.con)
        return np.flipud(self.rgb).copy()

    def segmentation(self, t: float) -> np.ndarray:
        """(H, W, 2) int32 [mjtObj type, object id] of what each pixel shows at time t (s), -1 where
        nothing (the background); cables (dashes too) are mjOBJ_TENDON. No labels, no overlay."""
        i = self._pose(t)
        self._draw_cables(self.log.tensions[i], False)
        self._draw_bases(i, False)
        self._draw_payload(i, False)
        self._add_path()
        scn, flags = self.scene, mujoco.mjtRndFlag
        scn.flags[flags.mjRND_SEGMENT] = scn.flags[flags.mjRND_IDCOLOR] = 1
        try:
            mujoco.mjr_render(self.rect, scn, self.con)
            mujoco.mjr_readPixels(self.rgb, None, self.rect, self.con)
        finally:
            scn.flags[flags.mjRND_SEGMENT] = scn.flags[flags.mjRND_IDCOLOR] = 0
        rgb = np.flipud(self.rgb).astype(np.int64)
        seg = rgb[..., 0] + 256 * rgb[..., 1] + 65536 * rgb[..., 2] - 1
        table = np.full((scn.ngeom + 1, 2), -1, np.int32)
        for k in range(scn.ngeom):
            table[k] = scn.geoms[k].objtype, scn.geoms[k].objid
        seg = np.where((seg >= 0) & (seg < scn.ngeom), seg, scn.ngeom)
        return table[seg]

    def free(self):
        self.con.free()


# --------------------------------------------------------------------------- jobs


def camera_names(model: mujoco.MjModel) -> list[str]:
    """The cameras a render can use: ``"fit"`` and the model's named cameras."""
    return [FIT_CAMERA] + [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, k) for k in range(model.ncam)]


def _check(robot, model, log, camera, width, height, fps):
    if camera != FIT_CAMERA and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        raise ValueError(f"camera {camera!r} is not in the model; use one of {camera_names(model)}")
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise ValueError(f"width, height = {width}, {height}: give even sizes >= 16 px (H.264 yuv420p)")
    if not (fps > 0 and np.isfinite(fps)):
        raise ValueError(f"fps = {fps}: give a positive frame rate")
    if log.qpos.shape[1] != model.nq:
        raise ValueError(f"RenderLog.qpos has {log.qpos.shape[1]} columns, the model has nq = {model.nq}")
    if log.tensions.shape[1] != robot.n_cables:
        raise ValueError(f"RenderLog.tensions has {log.tensions.shape[1]} columns, "
                         f"the robot has {robot.n_cables} cables")


def _run_job(job: dict, backend: str) -> dict:
    """Render a job with ``backend`` in this process; returns a RenderResult's fields."""
    import contextlib
    w, h = job["width"], job["height"]
    ctx = _make_context(backend, w, h)
    try:
        r = _FrameRenderer(job["robot"], job["model"], job["log"], job["camera"], w, h,
                           job["msaa"], job["event_hold"], job["fps"], job.get("labels", True),
                           skybox=job["kind"] == "still" or SKYBOX_IN_VIDEOS)
        try:
            times = job["times"]
            bar = contextlib.nullcontext()
            if job.get("progress"):
                from tqdm import tqdm
                bar = tqdm(total=len(times), desc=f"render ({backend})", unit="frame")
            t0 = _time.perf_counter()
            frames_out = None
            with bar:
                if job["kind"] == "video":
                    _write_video(job["out"], (r.frame(t) for t in times), w, h, job["fps"], bar)
                elif job["kind"] == "still":
                    _write_still(job["out"], r.frame(times[0]))
                elif job["kind"] == "segment":
                    frames_out = np.stack([r.segmentation(t) for t in times])
                else:
                    frames_out = np.stack([r.frame(t) for t in times])
            dt = _time.perf_counter() - t0
        finally:
            r.free()
    finally:
        ctx.free()
    return dict(path=job.get("out"), backend=backend, n_frames=len(times), width=w, height=h,
                fps=job["fps"], render_s=dt, frames=frames_out)


def _temp_beside(out) -> tuple[Path, Path]:
    """(absolute out path, a unique temporary path in its folder with the same suffix).

    Outputs are written to the temporary file and renamed onto ``out`` when complete, so
    an earlier file at ``out`` is never left partial, and a failed render leaves nothing.
    The absolute path (``/dir/pipe:1.mp4``) is a plain file to ffmpeg, never a protocol URL
    such as ``pipe:1`` or ``http:``.
    """
    out = Path(os.path.abspath(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=f".tmp{out.suffix}", dir=out.parent)
    os.close(fd)
    return out, Path(tmp)


def _write_still(out, frame):
    import imageio.v2 as iio
    out, tmp = _temp_beside(out)
    try:
        iio.imwrite(tmp, frame, format="png")
        os.chmod(tmp, default_mode())
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_video(out, frame_iter, w, h, fps, bar):
    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise RuntimeError("writing MP4 needs imageio-ffmpeg: pip install imageio-ffmpeg") from exc
    out, tmp = _temp_beside(out)
    try:
        # -f mp4: the container does not depend on the file name; the path is absolute (a file).
        gen = imageio_ffmpeg.write_frames(str(tmp), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                          macro_block_size=2, quality=7, ffmpeg_log_level="error",
                                          output_params=["-f", "mp4"])
        gen.send(None)
        try:
            for f in frame_iter:
                gen.send(np.ascontiguousarray(f))
                if hasattr(bar, "update"):
                    bar.update(1)
        finally:
            gen.close()
        os.chmod(tmp, default_mode())          # mkstemp made it 0o600
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _run_in_child(job: dict, backend: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="mcdpr_render_") as tmp:
        job_file, res_file = Path(tmp) / "job.pkl", Path(tmp) / "result.pkl"
        job_file.write_bytes(pickle.dumps(job))
        p = subprocess.run([sys.executable, "-m", "mcdpr_sim.render.offscreen", "--worker", str(job_file), str(res_file)],
                           env=_child_env(backend), stdout=subprocess.PIPE,
                           stderr=None if job.get("progress") else subprocess.PIPE, text=True)
        if not res_file.exists():
            tail = (p.stderr or "")[-2000:]
            raise RuntimeError(f"render child process ({backend}) exited with {p.returncode} "
                               f"and no result:\n{tail}")
        res = pickle.loads(res_file.read_bytes())
    if res["status"] == "unavailable":
        raise _BackendUnavailable(res["message"])
    if res["status"] != "ok":
        raise RuntimeError(f"render child process ({backend}) failed:\n{res['message']}")
    return res["result"]


def _dispatch(job: dict, backend: str | None, isolate: bool | None) -> tuple[RenderResult, np.ndarray | None]:
    errors = []
    for b in resolve_backends(backend):
        bound = process_backend()
        here = (isolate is False) or (isolate is None and bound in (None, b) and b not in _FAILED_HERE)
        try:
            res = _run_job(job, b) if here else _run_in_child(job, b)
        except _BackendUnavailable as exc:
            errors.append(str(exc))
            continue
        frames_out = res.pop("frames", None)
        return RenderResult(in_subprocess=not here, **res), frames_out
    tried = ", ".join(resolve_backends(backend))
    # One line: the command line prints it as its error line.
    raise RenderBackendError(f"no off-screen OpenGL backend works (tried {tried}): " + "; ".join(errors)
                             + "; install the system packages named, or choose a backend with "
                               "backend='egl'|'osmesa' (or MUJOCO_GL=egl|osmesa)")


def _job(kind, robot, model, log, out, times, camera, width, height, fps, msaa, event_hold, progress,
         labels=True):
    _check(robot, model, log, camera, width, height, fps)
    return dict(kind=kind, robot=robot, model=model, log=log, out=None if out is None else str(out),
                times=np.asarray(times, float), camera=camera, width=int(width), height=int(height),
                fps=float(fps), msaa=int(msaa), event_hold=float(event_hold), progress=bool(progress),
                labels=bool(labels))


# --------------------------------------------------------------------------- public


def render_video(robot: Robot, model: mujoco.MjModel, log: RenderLog, out_path: str | Path, *,
                 camera: str = FIT_CAMERA, width: int = 640, height: int = 480, fps: float = 30,
                 backend: str | None = None, event_hold: float = EVENT_HOLD, msaa: int = DEFAULT_MSAA,
                 isolate: bool | None = None, progress: bool = False, labels: bool = True) -> RenderResult:
    """Write an MP4 (H.264, yuv420p) of ``log`` to ``out_path``; returns a RenderResult.

    camera: ``"fit"`` (framed to the run, module docstring) or a model camera (``overview``
    fixed on the whole rho range, ``platform_track`` follows the platform);
    width, height even, px; fps frames per s (the log is subsampled, see the module
    docstring); backend: ``'egl'``, ``'osmesa'``, ``'auto'`` or None ($MUJOCO_GL, then
    auto); event_hold: s an event's banner stays on; msaa: anti-aliasing samples;
    isolate: None (child process only when needed), True (always), False (never);
    progress: a tqdm bar on stderr; labels: cable and base names. ``model`` is not changed.
    Raises RenderBackendError (with the apt-get fix) when no backend works.
    """
    job = _job("video", robot, model, log, out_path, log.frame_times(fps), camera, width, height, fps,
               msaa, event_hold, progress, labels)
    return _dispatch(job, backend, isolate)[0]


def render_still(robot: Robot, model: mujoco.MjModel, log: RenderLog, out_path: str | Path, *,
                 time: float | None = None, camera: str = FIT_CAMERA, width: int = 640, height: int = 480,
                 backend: str | None = None, event_hold: float = EVENT_HOLD, msaa: int = 4,
                 isolate: bool | None = None, labels: bool = True) -> RenderResult:
    """Write a PNG of the frame at ``time`` (s; default the middle of the log) to ``out_path``.

    Same options as ``render_video``; anti-aliased (msaa 4) by default since speed
    does not matter for one frame.
    """
    t = log.time[0] + 0.5 * log.duration if time is None else float(time)
    job = _job("still", robot, model, log, out_path, [t], camera, width, height, 30.0, msaa, event_hold, False,
               labels)
    return _dispatch(job, backend, isolate)[0]


def render_frames(robot: Robot, model: mujoco.MjModel, log: RenderLog, times: Sequence[float] | None = None, *,
                  camera: str = FIT_CAMERA, width: int = 640, height: int = 480, fps: float = 30,
                  backend: str | None = None, event_hold: float = EVENT_HOLD, msaa: int = DEFAULT_MSAA,
                  isolate: bool | None = None, labels: bool = True) -> tuple[np.ndarray, RenderResult]:
    """Frames (n, H, W, 3) uint8 at ``times`` (s; default the video frame times at ``fps``)
    and the RenderResult (path None). For tests and custom encoders."""
    times = log.frame_times(fps) if times is None else np.asarray(times, float)
    job = _job("frames", robot, model, log, None, times, camera, width, height, fps, msaa, event_hold, False,
               labels)
    res, frames_out = _dispatch(job, backend, isolate)
    return frames_out, res


def render_segmentation(robot: Robot, model: mujoco.MjModel, log: RenderLog, times: Sequence[float], *,
                        camera: str = FIT_CAMERA, width: int = 640, height: int = 480,
                        backend: str | None = None, isolate: bool | None = None) -> np.ndarray:
    """What each pixel of the frames at ``times`` (s) shows: (n, H, W, 2) int32 [mjtObj type,
    object id], -1 for the background (the same scene as ``render_frames``: cables, dashes,
    arrows and path included; no labels, no overlay). For tests: where the robot is."""
    job = _job("segment", robot, model, log, None, np.asarray(times, float), camera, width, height, 30.0, 0,
               EVENT_HOLD, False, False)
    return _dispatch(job, backend, isolate)[1]


# --------------------------------------------------------------------------- child process


def _worker(job_file: str, res_file: str) -> int:
    import traceback
    job = pickle.loads(Path(job_file).read_bytes())
    backend = os.environ["MCDPR_RENDER_BACKEND"]
    try:
        out = dict(status="ok", result=_run_job(job, backend))
    except _BackendUnavailable as exc:
        out = dict(status="unavailable", message=str(exc))
    except Exception:   # reported to the parent, which raises it
        out = dict(status="error", message=traceback.format_exc())
    Path(res_file).write_bytes(pickle.dumps(out))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m mcdpr_sim.render.offscreen --probe`` prints which backends work here."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) == 3 and argv[0] == "--worker":
        return _worker(argv[1], argv[2])
    status = {b: probe_backend(b) for b in BACKENDS}
    print(json.dumps({b: ("ok" if v is None else v) for b, v in status.items()}, indent=2))
    return 0 if any(v is None for v in status.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
