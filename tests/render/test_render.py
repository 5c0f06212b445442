"""Off-screen rendering: structure of the videos (not golden pixels) and backend errors.

Each backend renders a 1 s synthetic log (the platform moves along a line, one
cable's tension ramps, one event at 0.5 s). A backend whose library is missing is
skipped with the fix, unless CI=true (then it must run). The error path hides the
GL libraries from a child Python (a sitecustomize that makes ctypes fail to load
them) and checks the message names the apt packages.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.render import offscreen as render
from mcdpr_sim.robot import default_robot

ROOT = Path(__file__).resolve().parents[2]
FPS = 30
EVENT_T, EVENT_HOLD = 0.5, 0.2
# Thresholds on 8-bit pixel values, with H.264 (quality 7) coding noise of a few levels.
NOT_BLACK_MEAN = 8.0        # the scene has a lit floor and bases: mean well above this
RED_BANNER = 80.0           # banner: red - green in the bottom strip, about 200 when drawn
NO_BANNER = 30.0            # the floor's blue-grey there: red - green < 0


def _in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _require(backend: str):
    missing = render.missing_libraries(backend)
    if missing and not _in_ci():
        pytest.skip(f"{backend}: {', '.join(missing)} not found; {render.install_hint(backend)} "
                    "(this test always runs when CI=true)")


@pytest.fixture(scope="module")
def scene():
    robot = default_robot()
    model = mjcf.build_model(robot)
    data = mjcf.make_data(model)
    idx = mjcf.model_index(model, robot)
    t = np.linspace(0.0, 1.0, 201)
    qpos = np.tile(data.qpos, (len(t), 1))
    x0, y0 = qpos[0, idx.platform_qpos[0]], qpos[0, idx.platform_qpos[1]]
    path = np.stack([x0 + 0.3 * t, y0 - 0.3 * t], -1)
    qpos[:, idx.platform_qpos[0]], qpos[:, idx.platform_qpos[1]] = path[:, 0], path[:, 1]
    tau = np.tile([12.0, 20.0, 30.0, 40.0], (len(t), 1))
    tau[:, 0] = np.linspace(0.0, 45.0, len(t))
    log = render.RenderLog(t, qpos, tau, mu=1.0 - t, nu=0.5 * t,
                           events=[(EVENT_T, "tipping", "mb2 lifts")], planned_path=path)
    return robot, model, log


def _read_video(path: Path):
    import imageio_ffmpeg
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])
    return meta, frames


def _check_video(scene, backend: str, out: Path):
    robot, model, log = scene
    # labels off: their tension numbers change every frame, which is not what this compares
    res = render.render_video(robot, model, log, out, backend=backend, fps=FPS, event_hold=EVENT_HOLD, labels=False)
    assert res.backend == backend and out.is_file()
    meta, f = _read_video(out)
    times = log.frame_times(FPS)
    assert len(times) == 31 == res.n_frames
    assert f.shape == (len(times), 480, 640, 3)
    assert meta["codec"].startswith("h264") and "yuv420p" in meta["pix_fmt"]
    assert f.mean() > NOT_BLACK_MEAN and f.std() > NOT_BLACK_MEAN
    # frames change: the platform moves, the overlay's time changes
    step = np.abs(np.diff(f.astype(float), axis=0)).mean(axis=(1, 2, 3))
    assert np.all(step > 0.0)
    assert np.abs(f[-1].astype(float) - f[0]).mean() > 0.5        # the platform moved 0.42 m
    # event frames carry the red banner, the others do not
    active = np.array([bool(log.active_events(t, EVENT_HOLD)) for t in times])
    assert active.sum() == 6 and active[15] and not active[14]
    strip = f[:, -int(render.BANNER_FRACTION * 480) + 4:, :, :].astype(float)
    red = strip[..., 0].mean(axis=(1, 2)) - strip[..., 1].mean(axis=(1, 2))
    assert np.all(red[active] > RED_BANNER), red
    assert np.all(red[~active] < NO_BANNER), red
    # the event frame differs from its neighbour far more than neighbours differ otherwise
    assert np.abs(f[15].astype(float) - f[14]).mean() > 5 * step[~active[1:] & ~active[:-1]].max()
    return res


def test_video_egl(scene, tmp_path):
    _require("egl")
    res = _check_video(scene, "egl", tmp_path / "egl.mp4")
    robot, model, log = scene
    still = render.render_still(robot, model, log, tmp_path / "egl.png", backend="egl", time=EVENT_T)
    import imageio.v2 as iio
    img = iio.imread(still.path)
    assert img.shape == (480, 640, 3) and img.mean() > NOT_BLACK_MEAN
    assert res.in_subprocess == (render.process_backend() not in (None, "egl"))


def test_video_osmesa(scene, tmp_path):
    _require("osmesa")
    _check_video(scene, "osmesa", tmp_path / "osmesa.mp4")


@pytest.mark.parametrize("backend", render.BACKENDS)
def test_process_backend_names_the_bound_platform(backend):
    """A fresh process bound to ``backend`` reports it, and renders there without a child.

    PyOpenGL 4.0 uses one ``LinuxPlatform`` class for egl, glx and wayland, so a check on the
    platform's class name said 'linux' and sent every egl render to a child process.
    """
    _require(backend)
    code = textwrap.dedent("""
        import sys, numpy as np
        from mcdpr_sim import mjcf
        from mcdpr_sim.render import offscreen as render
        from mcdpr_sim.robot import default_robot
        assert render.process_backend() is None
        r = default_robot(); m = mjcf.build_model(r); d = mjcf.make_data(m)
        log = render.RenderLog([0.0, 1.0], np.tile(d.qpos, (2, 1)), np.full((2, 4), 10.0), [0, 0], [0, 0])
        res = render.render_still(r, m, log, sys.argv[2], backend=sys.argv[1], width=64, height=48)
        import OpenGL
        print(render.process_backend(), res.in_subprocess, OpenGL.__version__)
    """)
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    env.pop("MUJOCO_GL", None)
    with tempfile.TemporaryDirectory() as tmp:
        p = subprocess.run([sys.executable, "-c", code, backend, str(Path(tmp) / "x.png")], env=env,
                           capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    bound, in_child, version = p.stdout.split()[-3:]
    assert (bound, in_child) == (backend, "False"), f"PyOpenGL {version}: {p.stdout}"


def test_backends_render_the_same_scene(scene):
    """Both backends draw the same picture (same geometry, software rasterisers differ a little)."""
    _require("egl")
    _require("osmesa")
    robot, model, log = scene
    a, _ = render.render_frames(robot, model, log, [0.3], backend="egl")
    b, rb = render.render_frames(robot, model, log, [0.3], backend="osmesa", isolate=True)
    assert rb.in_subprocess and a.shape == b.shape == (1, 480, 640, 3)
    assert np.abs(a.astype(float) - b).mean() < 3.0


def test_tension_colours():
    tau_min, tau_max = np.array([5.0, 5.0, 5.0]), np.array([45.0, 45.0, 45.0])
    c = render.tension_rgba(np.array([0.0, 5.0, 45.0]), tau_min, tau_max)
    assert np.allclose(c[0], render.SLACK_RGBA)                   # slack: grey
    assert not np.allclose(c[1], c[2]) and c.shape == (3, 4)       # tau_min vs tau_max differ


def test_log_and_option_errors(scene):
    robot, model, log = scene
    with pytest.raises(ValueError, match="strictly increasing"):
        render.RenderLog([0.0, 0.0], log.qpos[:2], log.tensions[:2], [0, 0], [0, 0])
    with pytest.raises(ValueError, match="qpos"):
        render.RenderLog(log.time, log.qpos[:3], log.tensions, log.mu, log.nu)
    with pytest.raises(ValueError, match="not an off-screen GL backend"):
        render.render_video(robot, model, log, "x.mp4", backend="vulkan")
    with pytest.raises(ValueError, match="camera 'nope'"):
        render.render_video(robot, model, log, "x.mp4", camera="nope")
    with pytest.raises(ValueError, match="even sizes"):
        render.render_video(robot, model, log, "x.mp4", width=641)


_HIDE = textwrap.dedent("""
    import ctypes, os
    _hide = [s for s in os.environ.get("HIDE_GL_LIBS", "").split(",") if s]
    _orig = ctypes.CDLL.__init__
    def _init(self, name, *a, **k):
        if name and any(h.lower() in os.path.basename(str(name)).lower() for h in _hide):
            raise OSError(f"{name}: cannot open shared object file: No such file or directory")
        _orig(self, name, *a, **k)
    ctypes.CDLL.__init__ = _init
""")

_SCRIPT = textwrap.dedent("""
    import sys, numpy as np
    from mcdpr_sim import mjcf
    from mcdpr_sim.render import offscreen as render
    from mcdpr_sim.robot import default_robot
    r = default_robot(); m = mjcf.build_model(r); d = mjcf.make_data(m)
    log = render.RenderLog([0.0, 1.0], np.tile(d.qpos, (2, 1)), np.full((2, 4), 10.0), [0, 0], [0, 0])
    backend = None if sys.argv[1] == "auto" else sys.argv[1]
    try:
        render.render_still(r, m, log, sys.argv[2], backend=backend)
    except render.RenderBackendError as e:
        print(e); sys.exit(3)
    print("OK")
""")


def _run_hidden(tmp_path, hide: str, backend: str):
    (tmp_path / "sitecustomize.py").write_text(_HIDE)
    env = dict(os.environ, HIDE_GL_LIBS=hide, PYTHONPATH=f"{tmp_path}{os.pathsep}{ROOT}")
    env.pop("MUJOCO_GL", None)
    return subprocess.run([sys.executable, "-c", _SCRIPT, backend, str(tmp_path / "x.png")],
                          env=env, capture_output=True, text=True, timeout=120)


def test_missing_osmesa_names_the_package(tmp_path):
    p = _run_hidden(tmp_path, "libOSMesa", "osmesa")
    assert p.returncode == 3, p.stdout + p.stderr
    assert "libOSMesa.so.8 not found" in p.stdout and "apt-get install -y libosmesa6" in p.stdout
    assert len(p.stdout.strip().splitlines()) == 1, p.stdout          # one line: the CLI's error line
    # mujoco.osmesa.GLContext.__del__ on a context that was never made: no "Exception ignored".
    assert "Exception ignored" not in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_require_libraries_names_the_packages(monkeypatch):
    """The cheap check run before a simulation whose video is asked for: one line, both fixes."""
    monkeypatch.setattr(render, "missing_libraries", lambda b: [f"lib{b}.so"])
    with pytest.raises(render.RenderBackendError) as e:
        render.require_libraries("auto")
    msg = str(e.value)
    assert "\n" not in msg and "libosmesa6" in msg and "libegl1" in msg
    monkeypatch.setattr(render, "missing_libraries", lambda b: [] if b == "osmesa" else ["libEGL.so.1"])
    render.require_libraries("auto")                                  # one backend loads: fine
    with pytest.raises(render.RenderBackendError, match="libegl1"):
        render.require_libraries("egl")                               # an explicit choice is kept


def test_failed_video_keeps_the_earlier_file(scene, tmp_path, monkeypatch):
    """A render that fails part-way leaves an earlier video at the path as it was, and no temp file."""
    _require("egl")
    if render.process_backend() not in (None, "egl"):
        pytest.skip("this process's OpenGL is bound to another backend (the frame patch needs this process)")
    robot, model, log = scene
    out = tmp_path / "v.mp4"
    out.write_bytes(b"an earlier video")
    real, n = render._FrameRenderer.frame, [0]

    def frame(self, t):
        n[0] += 1
        if n[0] == 5:
            raise RuntimeError("GL lost")
        return real(self, t)

    monkeypatch.setattr(render._FrameRenderer, "frame", frame)
    with pytest.raises(RuntimeError, match="GL lost"):
        render.render_video(robot, model, log, out, backend="egl", isolate=False, width=64, height=48)
    assert out.read_bytes() == b"an earlier video"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


def test_protocol_like_names_are_plain_files(scene, tmp_path, monkeypatch):
    """pipe:1.mp4 (ffmpeg's stdout protocol) and http:x.mp4 are files of those names."""
    _require("egl")
    robot, model, log = scene
    monkeypatch.chdir(tmp_path)
    for name in ("pipe:1.mp4", "http:x.mp4"):
        res = render.render_video(robot, model, log, name, backend="egl", width=64, height=48, fps=5)
        assert (tmp_path / name).stat().st_size > 0 and res.n_frames == 6
        _, f = _read_video(tmp_path / name)
        assert f.shape == (6, 48, 64, 3)
    still = render.render_still(robot, model, log, "pipe:2.png", backend="egl", width=64, height=48)
    assert (tmp_path / "pipe:2.png").stat().st_size > 0 and still.n_frames == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["http:x.mp4", "pipe:1.mp4", "pipe:2.png"]
    from mcdpr_sim.jsonio import default_mode
    assert all(p.stat().st_mode & 0o777 == default_mode() for p in tmp_path.iterdir())   # not mkstemp's 0600


def test_missing_both_names_both_packages(tmp_path):
    p = _run_hidden(tmp_path, "libEGL,libOSMesa", "auto")
    assert p.returncode == 3, p.stdout + p.stderr
    assert "apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri" in p.stdout
    assert "apt-get install -y libosmesa6" in p.stdout
    assert "Traceback" not in p.stdout and len(p.stdout.strip().splitlines()) == 1, p.stdout


def test_auto_falls_back_to_osmesa(tmp_path):
    _require("osmesa")
    p = _run_hidden(tmp_path, "libEGL", "auto")
    assert p.returncode == 0 and "OK" in p.stdout, p.stdout + p.stderr
    assert (tmp_path / "x.png").is_file()


@pytest.mark.parametrize("backend", render.BACKENDS)
def test_probe_in_a_child_process(backend):
    """probe_backend(isolate=True) runs its probe in a child (the paper case calls it first)."""
    _require(backend)
    assert render.probe_backend(backend, isolate=True) is None


# --------------------------------------------------------------------------- what a frame shows

#: The robot (bases, masts, platform, cables) must cover at least this fraction of the frame's
#: columns (issue 16: it filled the middle third of the old fixed overview camera).
MIN_ROBOT_WIDTH = 0.5
#: Mean colours of two cables at 10 N and 40 N (of 45 N) must differ by at least this much
#: (Euclidean distance of 8-bit RGB); the old 0-200 N scale gave about 10.
MIN_CABLE_COLOUR_DISTANCE = 60.0
#: A slack cable is drawn grey (channel spread below this) and thin and dashed: at most this
#: fraction of the pixels the same cable covers taut.
SLACK_GREY_SPREAD = 30.0
SLACK_MAX_PIXEL_RATIO = 0.4


@pytest.fixture(scope="module")
def deployed():
    """The paper robot with base 2 deployed at rho_2 = 2.2 m, the platform between the bases, and a
    1 s log whose cable tensions are 10, 40, 25, 30 N (cable 0 slack in the second half)."""
    robot = default_robot()
    rho = np.array([0.0, 2.2])
    model = mjcf.build_model(robot, rho)
    data = mjcf.make_data(model)
    t = np.linspace(0.0, 1.0, 11)
    qpos = np.tile(data.qpos, (len(t), 1))
    tau = np.tile([10.0, 40.0, 25.0, 30.0], (len(t), 1))
    tau[t >= 0.5, 0] = -1.0                      # below tau_min = 0 N: slack
    log = render.RenderLog(t, qpos, tau, mu=np.ones_like(t), nu=np.ones_like(t))
    return robot, model, log


def _cable_pixels(robot, model, seg, cable):
    tid = mjcf.model_index(model, robot).tendon[cable]
    return (seg[..., 0] == int(render.mujoco.mjtObj.mjOBJ_TENDON)) & (seg[..., 1] == tid)


def test_robot_spans_half_the_frame(deployed):
    """The default camera ("fit") frames the run: the robot's pixels cover >= half the columns."""
    _require("egl")
    robot, model, log = deployed
    seg = render.render_segmentation(robot, model, log, [0.0], backend="egl")[0]
    idx = mjcf.model_index(model, robot)
    robot_px = (seg[..., 0] >= 0) & ~((seg[..., 0] == int(render.mujoco.mjtObj.mjOBJ_GEOM))
                                       & (seg[..., 1] == idx.floor_geom))
    cols = np.flatnonzero(robot_px.any(axis=0))
    span = (cols.max() - cols.min() + 1) / seg.shape[1]
    covered = robot_px.any(axis=0).mean()
    assert span >= MIN_ROBOT_WIDTH and covered >= MIN_ROBOT_WIDTH, (span, covered)
    # ... and stays inside the frame, clear of the top overlay rows.
    assert 0 < cols.min() and cols.max() < seg.shape[1] - 1
    rows = np.flatnonzero(robot_px.any(axis=1))
    assert rows.min() > 0.1 * seg.shape[0], rows.min()
    # The old fixed overview camera: what the issue saw (for the record, a much smaller robot).
    seg_old = render.render_segmentation(robot, model, log, [0.0], backend="egl", camera="overview")[0]
    robot_old = (seg_old[..., 0] >= 0) & ~((seg_old[..., 0] == int(render.mujoco.mjtObj.mjOBJ_GEOM))
                                           & (seg_old[..., 1] == idx.floor_geom))
    assert robot_old.any(axis=0).mean() < covered


def test_cables_coloured_by_tension_and_slack_drawn_differently(deployed):
    _require("egl")
    robot, model, log = deployed
    times = [0.0, 0.6]
    frames, _ = render.render_frames(robot, model, log, times, backend="egl", labels=False)
    seg = render.render_segmentation(robot, model, log, times, backend="egl")
    f0 = frames[0].astype(float)
    m10, m40 = _cable_pixels(robot, model, seg[0], 0), _cable_pixels(robot, model, seg[0], 1)
    assert m10.sum() > 200 and m40.sum() > 200                  # CABLE_PX wide: hundreds of pixels
    c10, c40 = f0[m10].mean(0), f0[m40].mean(0)
    assert np.linalg.norm(c10 - c40) > MIN_CABLE_COLOUR_DISTANCE, (c10, c40)
    # cable 0 slack at 0.6 s: grey, and thin and dashed (far fewer pixels than taut at 0.0 s)
    slack = _cable_pixels(robot, model, seg[1], 0)
    grey = frames[1].astype(float)[slack].mean(0)
    assert 0 < slack.sum() < SLACK_MAX_PIXEL_RATIO * m10.sum(), (slack.sum(), m10.sum())
    assert grey.max() - grey.min() < SLACK_GREY_SPREAD, grey
    assert c10.max() - c10.min() > 2 * SLACK_GREY_SPREAD             # the taut one is coloured


def test_tension_scale_follows_the_run():
    """The colour scale spans what the run reaches (rounded up), not a far-away tau_max."""
    lo, hi = render.tension_scale(np.zeros(4), np.full(4, 200.0), np.array([[12.0, 31.0, 20.0, 25.0]]))
    assert (lo, hi) == (0.0, 40.0)
    assert render.tension_scale(np.zeros(4), np.full(4, 45.0), np.array([[12.0, 44.0]])) == (0.0, 45.0)
    assert render.tension_scale(np.full(4, 5.0), np.full(4, 45.0), None) == (5.0, 45.0)
    a, b = render.tension_rgba(np.array([12.0, 31.0]), np.zeros(2), np.full(2, 200.0), scale=(lo, hi))
    assert np.abs(a - b).max() > 0.2                            # on 0-200 N they were 0.06 apart


def test_banner_wraps_and_stacks_every_event():
    char_w = np.full(127, 10.0)                                 # a 10 px monospace font
    text = "SATURATION: c21 at tau_max and c22 at tau_max while mb2 lifts its right foot @ 2.62 s"
    lines = render.wrap_text(text, 200, char_w)
    assert len(lines) > 1 and all(render.text_width(ln, char_w) <= 200 for ln in lines)
    assert " ".join(lines) == text                              # nothing cut off
    assert "".join(render.wrap_text("x" * 55, 200, char_w)) == "x" * 55


def test_overlapping_events_grow_the_banner(deployed):
    """Three overlapping events: the banner holds a line each (taller than one event's)."""
    _require("egl")
    robot, model, log = deployed
    evs = [(0.1, "saturation", "c21 at tau_max (45 N) while the base accelerates"),
           (0.12, "tipping", "mb2 right foot lifted"), (0.14, "slack", "c11 below tau_min")]
    one = render.RenderLog(log.time, log.qpos, log.tensions, log.mu, log.nu, events=evs[:1])
    three = render.RenderLog(log.time, log.qpos, log.tensions, log.mu, log.nu, events=evs)
    f1 = render.render_frames(robot, model, one, [0.2], backend="egl")[0][0].astype(float)
    f3 = render.render_frames(robot, model, three, [0.2], backend="egl")[0][0].astype(float)

    def banner_rows(f):
        red = (f[..., 0] - f[..., 1] > RED_BANNER).mean(axis=1) > 0.5   # rows mostly banner red
        k = 0
        while k < len(red) and red[-1 - k]:
            k += 1
        return k
    assert banner_rows(f1) >= int(render.BANNER_FRACTION * 480) - 2
    assert banner_rows(f3) > 1.5 * banner_rows(f1), (banner_rows(f1), banner_rows(f3))


def test_planned_path_of_a_plan_log():
    from mcdpr_sim.render.replay import planned_path_of

    ref = np.zeros((100, 3))
    assert planned_path_of({"pose_ref": ref}) is None             # a static hold: no path
    ref[:, 0] = np.linspace(0.5, 1.4, 100)
    assert planned_path_of({"pose_ref": ref}).shape == (100, 2)
    assert planned_path_of({}) is None


def test_parse_size():
    assert render.parse_size("1280x720") == (1280, 720)
    for bad in ("1280", "641x480", "8x8", "axb", "100000x2"):
        with pytest.raises(ValueError, match="size"):
            render.parse_size(bad)


#: Where the payload box is drawn, the frame differs from the same frame without it by more than this
#: (8-bit, summed over RGB; the box is orange on a black or grey background).
BOX_DIFF = 120.0


def test_payload_waits_at_the_pick_point_then_rides_under_the_platform(deployed):
    """A 1.5 kg object picked at 0.5 s: before, a box where the platform is at 0.5 s; after, a box
    under the platform wherever it is; a log without payload draws none."""
    _require("egl")
    robot, model, log = deployed
    idx = mjcf.model_index(model, robot)
    qpos = log.qpos.copy()
    qpos[:, idx.platform_qpos[0]] += np.linspace(-0.4, 0.4, len(log.time))    # the platform moves right
    payload = np.where(log.time >= 0.5, 1.5, 0.0)
    moving = render.RenderLog(log.time, qpos, log.tensions, log.mu, log.nu, payload=payload)
    bare = render.RenderLog(log.time, qpos, log.tensions, log.mu, log.nu)
    times = [0.0, 0.5, 1.0]
    f_pay, _ = render.render_frames(robot, model, moving, times, backend="egl", labels=False)
    f_bare, _ = render.render_frames(robot, model, bare, times, backend="egl", labels=False)

    def box_columns(a, b):
        diff = np.abs(a.astype(float) - b.astype(float)).sum(-1) > BOX_DIFF
        cols = np.flatnonzero(diff.any(axis=0))
        return (cols.mean(), diff.sum()) if cols.size else (None, 0)

    c = [box_columns(a, b) for a, b in zip(f_pay, f_bare)]
    assert all(x is not None and n > 100 for x, n in c), c      # a box of some hundred pixels each time
    assert abs(c[0][0] - c[1][0]) < 3               # waiting at the pick point (the platform at 0.5 s)
    assert c[2][0] > c[1][0] + 20                   # carried: it moved right with the platform
    with pytest.raises(ValueError, match="payload"):
        render.RenderLog(log.time, qpos, log.tensions, log.mu, log.nu, payload=np.zeros(3))
