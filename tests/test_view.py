"""``mcdpr view``: a clear one-line refusal where no window can open, and the playback loop
(driven by a stand-in for MuJoCo's passive viewer, since test machines have no display)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mcdpr_sim import view

ROOT = Path(__file__).resolve().parents[1]


def _mcdpr(args, **env_changes):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}
    env.update(env_changes)
    return subprocess.run([sys.executable, "-m", "mcdpr_sim.cli", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)


def test_help_exits_0():
    p = _mcdpr(["view", "--help"])
    assert p.returncode == 0 and "PLAN" in p.stdout.upper() and "display" in p.stdout


@pytest.mark.parametrize("env, needle", [({}, "no display here"),
                                         ({"DISPLAY": ":0", "MUJOCO_GL": "egl"}, "MUJOCO_GL=egl")],
                         ids=["headless", "offscreen-gl"])
def test_headless_is_one_clear_line(tmp_path, env, needle):
    plan = tmp_path / "P1.json"
    plan.write_text("{}")                    # checked for a display before it is read
    p = _mcdpr(["view", str(plan)], **env)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert "needs a display" in lines[0] and needle in lines[0] and "mcdpr render" in lines[0]
    assert "Traceback" not in p.stderr and p.stdout == ""


def test_bad_target_is_refused_first(tmp_path):
    p = _mcdpr(["view", str(tmp_path / "none.npz")])
    assert p.returncode == 2 and "no such file" in p.stderr
    p = _mcdpr(["view", str(tmp_path / "x.txt")])
    assert p.returncode == 2 and "plan file (.json" in p.stderr


def test_display_problem():
    assert view.display_problem({"DISPLAY": ":1"}, "linux") is None
    assert view.display_problem({"WAYLAND_DISPLAY": "wayland-0"}, "linux") is None
    assert "no display" in view.display_problem({}, "linux")
    assert view.display_problem({}, "darwin") is None
    assert "osmesa" in view.display_problem({"DISPLAY": ":1", "MUJOCO_GL": "osmesa"}, "linux")


class _FakeViewer:
    """Stands in for mujoco.viewer's passive handle: runs ``frames`` loop turns."""

    def __init__(self, frames):
        self.left, self.synced = frames, 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def is_running(self):
        self.left -= 1
        return self.left >= 0

    def lock(self):
        import contextlib
        return contextlib.nullcontext()

    def sync(self):
        self.synced += 1


def test_play_loops_over_the_log(monkeypatch):
    import mujoco
    import mujoco.viewer

    from mcdpr_sim import mjcf
    from mcdpr_sim.robot import default_robot

    robot = default_robot()
    model = mjcf.build_model(robot)
    data = mjcf.make_data(model)
    idx = mjcf.model_index(model, robot)
    t = np.linspace(0.0, 0.2, 21)
    qpos = np.tile(data.qpos, (len(t), 1))
    qpos[:, idx.platform_qpos[0]] += np.linspace(0.0, 0.1, len(t))
    tau = np.tile([10.0, 40.0, 20.0, 30.0], (len(t), 1))
    fake = _FakeViewer(frames=30)
    seen = {}

    def launch_passive(m, d, **kw):
        seen["data"] = d
        return fake

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch_passive)
    assert view.play(robot, model, {"time": t, "qpos": qpos, "tau": tau}, speed=4.0) == 0
    assert fake.synced == 30
    x = seen["data"].qpos[idx.platform_qpos[0]]
    assert qpos[0, idx.platform_qpos[0]] <= x <= qpos[-1, idx.platform_qpos[0]]
    rgba = model.tendon_rgba[idx.tendon]
    assert not np.allclose(rgba[0], rgba[1])            # 10 N and 40 N: different colours


@pytest.fixture(scope="module")
def quick_plan(tmp_path_factory):
    """A quick plan of the paper case (`mcdpr plan --quick`)."""
    from mcdpr_sim.cli import main

    out = tmp_path_factory.mktemp("planner")
    assert main(["-q", "plan", "--quick", "--out", str(out)]) == 0
    return out


class _ClosableViewer(_FakeViewer):
    def close(self):
        self.closed = True


def test_live_runs_the_controller_in_the_viewer_and_stops_when_closed(monkeypatch, quick_plan):
    """--live: the viewer gets the run's own model and data, is synced every 1/60 s of simulated
    time while the controller runs, and closing the window ends the run (return 0)."""
    import mujoco
    import mujoco.viewer

    from mcdpr_sim.robot import default_robot
    from mcdpr_sim.sim.runner import SimOptions

    fake = _ClosableViewer(frames=40)
    seen = {}

    def launch_passive(m, d, **kw):
        seen["model"], seen["data"] = m, d
        return fake

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch_passive)
    monkeypatch.setattr(view.time, "sleep", lambda s: None)          # no pacing in the test
    plan = quick_plan / "plans" / "P1.json"
    assert view.live(default_robot(), plan, SimOptions(), speed=1.0) == 0
    assert fake.synced == 40 and fake.closed                        # closed on its 41st look: the run stopped
    assert seen["data"].time > 39 * view.LivePacer.FRAME_S          # the run's own data, stepped by the runner


def test_on_step_sees_every_step_and_changes_nothing(quick_plan):
    from mcdpr_sim.robot import default_robot
    from mcdpr_sim.sim.runner import SimOptions, run_plan

    plan = quick_plan / "plans" / "P1.json"
    times = []
    a = run_plan(default_robot(), plan, options=SimOptions(fused=False), duration=0.3)
    b = run_plan(default_robot(), plan, options=SimOptions(on_step=lambda m, d, t: times.append(t)), duration=0.3)
    assert len(times) == len(b.log["time"]) and np.allclose(times, b.log["time"])
    for k in a.log:
        np.testing.assert_array_equal(a.log[k], b.log[k])
    assert "on_step" not in b.header["options"]


def test_live_needs_a_plan(tmp_path):
    log = tmp_path / "run.npz"
    log.write_bytes(b"x")
    p = _mcdpr(["view", str(log), "--live"], DISPLAY=":0")
    assert p.returncode == 2 and "--live" in p.stderr and "log" in p.stderr
