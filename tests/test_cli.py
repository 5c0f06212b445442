"""The mcdpr command: JSON output and one-line errors (exit 2, no traceback)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from mcdpr_sim.cli import main


def test_margin_json(capsys):
    assert main(["margin", "--rho", "0,2", "--pose", "1,1,0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["aws_status"] == "OK" and out["mu"] > 0 and out["nu"] > 0


@pytest.mark.parametrize("argv, needle", [
    (["margin", "--robot", "nope", "--rho", "0,2", "--pose", "1,1,0"], "unknown robot 'nope'"),
    (["margin", "--rho", "0", "--pose", "1,1,0"], "--rho: expected 2"),
    (["margin", "--rho", "0,2", "--pose", "1,1,zero"], "--pose: expected 3"),
    (["margin", "--robot", "missing.toml", "--rho", "0,2", "--pose", "1,1,0"], "no such robot file"),
])
def test_bad_input_is_one_line(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_help_runs_as_a_command():
    res = subprocess.run([sys.executable, "-m", "mcdpr_sim.cli", "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "paper" in res.stdout and "margin" in res.stdout


def test_simulate_and_render_bad_files(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": 1}')
    assert main(["simulate", str(bad), "--out", str(tmp_path / "x.npz")]) == 2
    assert "not a plan file" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()                    # nothing half-written
    assert main(["simulate", str(tmp_path / "none.json")]) == 2
    assert "no such plan file" in capsys.readouterr().err
    assert main(["render", str(bad)]) == 2
    assert "not a simulation log" in capsys.readouterr().err


def test_missing_gl_backend_names_the_package(tmp_path):
    """MUJOCO_GL=osmesa with libOSMesa unloadable: one line with the apt-get fix, before mujoco imports."""
    import os
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(
        "import ctypes\n_real = ctypes.CDLL.__init__\n"
        "def _init(self, name, *a, **k):\n"
        "    if name and 'OSMesa' in str(name):\n        raise OSError(name + ': cannot open shared object file')\n"
        "    _real(self, name, *a, **k)\n"
        "ctypes.CDLL.__init__ = _init\n")
    env = {**os.environ, "MUJOCO_GL": "osmesa", "PYTHONPATH": str(site)}
    res = subprocess.run([sys.executable, "-m", "mcdpr_sim.cli", "margin", "--rho", "0,2", "--pose", "1,1,0"],
                         capture_output=True, text=True, env=env)
    assert res.returncode == 2, res.stderr
    assert "apt-get install -y libosmesa6" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("body, needle", [
    ('{"schema": "mcdpr-sim/plan", "schema_version": 1, "points": []}', "points must be"),
    ('{"schema": "mcdpr-sim/plan", "schema_version": 1, "robot": "x", "points": {"k": [0]}}', "robot must be a table"),
    ('{"schema": "mcdpr-sim/plan", "schema_version": 1, "points": {"k": [0], "time": 3}}', "points.time"),
])
def test_malformed_plan_is_one_line(tmp_path, capsys, body, needle):
    bad = tmp_path / "plan.json"
    bad.write_text(body)
    assert main(["simulate", str(bad), "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_render_refuses_a_log_of_another_robot(tmp_path, capsys):
    import numpy as np

    from mcdpr_sim.robot import default_robot
    from mcdpr_sim.sim.runner import WrenchRamp, run_scenario
    log = tmp_path / "run.npz"
    run_scenario(default_robot(), np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]),
                 WrenchRamp((0.0, 9.81, 0.0), (0.0, 0.0, 0.0), 0.0), duration=0.01, out=log)
    assert main(["render", str(log), "--robot", "light_bases"]) == 2
    assert "simulated with robot 'planar_fastkit'" in capsys.readouterr().err


def test_margin_refuses_a_zero_length_cable(capsys):
    """The degenerate state where mu = -inf (a cable of zero length) is refused, naming the cable."""
    assert main(["margin", "--rho=0,2", "--pose=0.5,2.1,0"]) == 2
    assert "cable 'c11' has zero length" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--pose=1,1,0"], ["--pose=1,1,0", "--wrench=0,1e9,0"]], ids=["inside", "far-outside"])
def test_margin_prints_strict_json(capsys, argv):
    """Output is strict JSON (null, never -Infinity or NaN)."""
    assert main(["margin", "--rho=0,2", *argv]) == 0
    text = capsys.readouterr().out
    assert "Infinity" not in text and "NaN" not in text
    out = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert out["robot"] == "planar_fastkit"


@pytest.mark.parametrize("argv, needle", [
    (["margin", "--rho=0,nan", "--pose=1,1,0"], "--rho"),
    (["margin", "--rho=0,2", "--pose=1,inf,0"], "--pose"),
    (["margin", "--rho=0,2", "--pose=1,1,0", "--wrench=0,9.81"], "--wrench"),
    (["margin", "--robot", "nope", "--rho=0,2", "--pose=1,1,0"], "unknown robot 'nope'"),
])
def test_hostile_margin_arguments_are_one_line(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_version(capsys):
    from mcdpr_sim import __version__

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"mcdpr {__version__}"


@pytest.mark.parametrize("rho", ["0,2", "+0, 2.0", "0.,.2e1", " 0 ,2E0 "])
def test_plain_number_spellings_are_read(capsys, rho):
    assert main(["margin", f"--rho={rho}", "--pose=1,1,0"]) == 0
    assert json.loads(capsys.readouterr().out)["rho_m"] == [0.0, 2.0]


@pytest.mark.parametrize("rho", ["1_0,2", "nan,2", "inf,2", "0x1,2", "0,2j", "\uff10,2"])
def test_other_number_spellings_are_refused(capsys, rho):
    assert main(["margin", f"--rho={rho}", "--pose=1,1,0"]) == 2
    err = capsys.readouterr().err
    assert "--rho: expected 2 comma-separated numbers" in err and len(err.strip().splitlines()) == 1


def test_argparse_errors_are_one_line_with_the_fix(capsys):
    assert main(["margin", "--rho", "-1,2", "--pose", "1,1,0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mcdpr: error: margin: ") and "write --rho=-1,2" in err and err.count("\n") == 1
    assert main(["validate", "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err


# --------------------------------------------------------------------------- robots from plans and logs, plan, models

@pytest.fixture(scope="module")
def quick_plan(tmp_path_factory):
    """A quick plan of the paper case (P1.json), made with `mcdpr plan --quick` (no convergence study)."""
    out = tmp_path_factory.mktemp("planner")
    assert main(["plan", "--quick", "--out", str(out)]) == 0
    return out


def test_plan_prints_a_table_not_json(quick_plan, capsys, tmp_path):
    assert main(["plan", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "fastest feasible pair: t1 = " in out and "plan  t1 (s)  t2 (s)" in out
    assert not any(line.lstrip().startswith(("{", "grid {")) for line in out.splitlines())
    assert not (tmp_path / "convergence.txt").exists()           # the study is opt-in (--convergence)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "convergence" not in summary and summary["fastest_pair"]["f1_s"] > 0


def test_plan_robot_overrides_the_task(tmp_path, capsys):
    assert main(["plan", "--quick", "--robot", "light_bases", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.startswith("robot light_bases,")
    plan = json.loads((tmp_path / "plans" / "P1.json").read_text())
    assert plan["robot"]["name"] == "light_bases"
    assert main(["plan", "--quick", "--robot", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "unknown robot 'nope'" in capsys.readouterr().err


def test_simulate_and_render_take_the_robot_from_the_plan_and_log(quick_plan, tmp_path, capsys):
    from mcdpr_sim.render.offscreen import missing_libraries

    log = tmp_path / "P1.npz"
    assert main(["simulate", str(quick_plan / "plans" / "P1.json"), "--out", str(log)]) == 0   # no --robot
    assert json.loads(capsys.readouterr().out)["stop"] == "completed"
    if missing_libraries("egl") and missing_libraries("osmesa"):
        pytest.skip("no GL library for the render half")
    video = tmp_path / "P1.mp4"
    assert main(["render", str(log), "--out", str(video), "--size", "160x120", "--fps", "5",
                 "--camera", "overview"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robot"] == "planar_fastkit" and out["size"] == [160, 120] and out["fps"] == 5.0
    assert video.stat().st_size > 0 and video.with_suffix(".png").is_file()


def test_render_finds_a_shipped_robot_by_the_logs_name(tmp_path, capsys):
    from mcdpr_sim.robot import resolve_robot
    from mcdpr_sim.sim.runner import WrenchRamp, run_scenario

    robot = resolve_robot("light_bases")
    log = tmp_path / "run.npz"
    run_scenario(robot, robot.default_rho(), np.array([1.0, 1.0, 0.0]),
                 WrenchRamp((0.0, robot.platform.mass * robot.gravity, 0.0), (0.0, 0.0, 0.0), 0.0), duration=0.01,
                 out=log)
    assert main(["render", str(log), "--size", "15x15"]) == 2          # options refused before any work
    assert "--size" in capsys.readouterr().err
    assert main(["render", str(log), "--camera", "top"]) == 2
    assert "--camera 'top'" in capsys.readouterr().err
    from mcdpr_sim.cli import _robot_of_log
    from mcdpr_sim.sim.logs import read_log
    assert _robot_of_log(read_log(log)[0], str(log)).name == "light_bases"


def test_a_log_of_an_unknown_robot_asks_for_robot(tmp_path):
    from mcdpr_sim.cli import UsageError, _robot_of_log

    header = {"inputs": {"robot_name": "my_robot", "robot_fingerprint": "0" * 64}}
    with pytest.raises(UsageError, match="pass --robot"):
        _robot_of_log(header, "run.npz")


def test_models_of_a_users_robot(tmp_path, capsys):
    import mujoco

    from mcdpr_sim.robot import ROBOTS_DIR
    text = (ROBOTS_DIR / "planar_fastkit.toml").read_text().replace('name = "planar_fastkit"', 'name = "my_robot"', 1)
    (tmp_path / "my_robot.toml").write_text(text)
    out = tmp_path / "models"
    assert main(["models", str(tmp_path / "my_robot.toml"), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out / 'my_robot'}"
    for name in ("my_robot.xml", "scene.xml", "README.md"):
        assert (out / "my_robot" / name).is_file()
    m = mujoco.MjModel.from_xml_path(str(out / "my_robot" / "scene.xml"))
    assert m.nkey == 1 and m.key_ctrl[0, :4].min() > 0                  # it stands: static tensions
    assert main(["models", str(tmp_path / "none.toml"), "--out", str(out)]) == 2
    assert "no such robot file" in capsys.readouterr().err


def test_validate_prints_a_table_and_one_summary_line(tmp_path, capsys, monkeypatch):
    """`mcdpr validate` ends with one line a person reads; the JSON summary only with --json."""
    from mcdpr_sim import validation
    from mcdpr_sim.validation import campaign

    real = validation.run_campaign

    def tiny(out, quick=False, workers=None, progress=True):      # one static case: seconds, not minutes
        return real(out, quick=quick, workers=1, progress=False, size=campaign.Size(1, 1, True, (), ()),
                    groups=(("light_bases", "classic"),))

    monkeypatch.setattr(validation, "run_campaign", tiny)
    out = tmp_path / "v"
    assert main(["validate", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    lines = text.strip().splitlines()
    assert lines[0].startswith("static group") and "light_bases / classic" in text
    assert lines[-1].startswith("validation: 1 static case, 1 agree") and lines[-1].endswith(f"report {out / 'report.md'}")
    assert "{" not in text and len(lines) < 10
    assert main(["validate", "--out", str(out), "--json"]) == 0         # the cached case: loaded
    summary = json.loads(capsys.readouterr().out)
    assert summary["static"]["cases"] == 1 and summary["cache"]["loaded"] == 1
    assert json.loads((out / "summary.json").read_text())["static"]["cases"] == 1


# --------------------------------------------------------------------------- -q / -v (logging on stderr)

def test_quiet_plan_prints_the_results_and_nothing_on_stderr(quick_plan, tmp_path, capsys):
    """-q: no --quick note, no compile notice, no bar; stdout as without -q. Before or after the subcommand."""
    assert main(["plan", "--quick", "--out", str(tmp_path / "a")]) == 0
    plain = capsys.readouterr()
    assert "mcdpr: note: --quick replaces" in plain.err                  # the default: the note
    for argv in (["-q", "plan", "--quick", "--out", str(tmp_path / "b")],
                 ["plan", "--quick", "--quiet", "--out", str(tmp_path / "b")]):
        assert main(argv) == 0
        quiet = capsys.readouterr()
        assert quiet.err == ""
        assert quiet.out.replace(str(tmp_path / "b"), "OUT") == plain.out.replace(str(tmp_path / "a"), "OUT")


def test_quiet_hides_the_compile_notice_and_its_bar(monkeypatch, capsys):
    """The first-run compile notice is a WARNING of mcdpr.compiled: shown by default, hidden by -q
    (a stand-in layer, so that nothing compiles)."""
    from types import SimpleNamespace

    from mcdpr_sim import compiled
    from mcdpr_sim.cli import _stderr_log, _warm_up

    monkeypatch.setattr(compiled, "uncached_layers", lambda layers=None: ["analytic"])
    monkeypatch.setitem(compiled.WARM_UPS, "analytic", lambda: None)
    with _stderr_log(0):
        _warm_up(SimpleNamespace(quiet=False), ("analytic",))
    err = capsys.readouterr().err
    assert err.startswith("mcdpr: first run here: compiling the numba kernels (analytic;") and "compile kernels" in err
    with _stderr_log(-1):
        _warm_up(SimpleNamespace(quiet=True), ("analytic",))
    assert capsys.readouterr().err == ""


def test_verbose_says_each_stage(quick_plan, tmp_path, capsys):
    assert main(["-v", "simulate", str(quick_plan / "plans" / "P1.json"), "--out", str(tmp_path / "run.npz")]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["stop"] == "completed"                   # stdout: the results alone
    lines = cap.err.splitlines()
    assert all(ln.startswith("mcdpr: ") for ln in lines), lines
    assert any("simulate: plan " in ln and "robot planar_fastkit" in ln for ln in lines), lines
    assert any("model built and" in ln and "steps simulated" in ln and " s (loop " in ln for ln in lines), lines
    assert any(ln == f"mcdpr: simulate: wrote {tmp_path / 'run.npz'}" for ln in lines), lines
    assert main(["plan", "--quick", "--out", str(tmp_path / "p"), "--verbose"]) == 0
    err = capsys.readouterr().err
    assert "mcdpr: plan: planned in " in err and "mcdpr: plan: wrote 3 plans" in err
    assert main(["margin", "--rho", "0,2", "--pose", "1,1,0"]) == 0     # the default: no INFO lines
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv, needle", [
    (["-q", "margin", "--rho", "0", "--pose", "1,1,0"], "--rho: expected 2"),
    (["margin", "-q", "--robot", "nope", "--rho", "0,2", "--pose", "1,1,0"], "unknown robot 'nope'"),
    (["-q", "plan", "--quick", "--robot", "nope"], "unknown robot 'nope'"),
    (["-q", "-v", "margin", "--rho", "0,2", "--pose", "1,1,0"], "not allowed with argument -q/--quiet"),
])
def test_errors_under_quiet_are_one_line(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("mcdpr: error: ") and needle in err and err.count("\n") == 1, err


def test_errors_under_verbose_are_one_line_after_the_stages(capsys):
    assert main(["-v", "margin", "--rho", "0", "--pose", "1,1,0"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("mcdpr: margin: robot planar_fastkit (")              # the stage before it
    assert [ln for ln in lines if "error" in ln] == [lines[-1]] and "--rho: expected 2" in lines[-1], lines


TINY_TWO_BASE_TASK = """
name = "tiny_left_pick"
[path]
points = [[0.55, 0.8], [0.3, 1.2], [1.2, 0.8]]
phi = 0.0
[[segments]]
name = "pick"
mass = 1.0
points = 5
[[segments]]
name = "place"
mass = 2.5
points = 5
[time]
law = "quintic"
sampling = "time"
t_max = [6.0, 6.0]
t_step = 1.0
dwell = 0.0
"""


def test_plan_takes_a_robot_with_two_active_bases_and_simulate_follows_it(tmp_path, capsys):
    """`mcdpr plan` routes a two-active-base robot to planners.two_bases; its plan runs closed loop."""
    from pathlib import Path

    robot = Path(__file__).resolve().parents[1] / "scenarios" / "robots" / "two_active.toml"
    task = tmp_path / "tiny.toml"
    task.write_text(TINY_TWO_BASE_TASK)
    assert main(["-q", "plan", "--robot", str(robot), "--task", str(task), "--out", str(tmp_path / "p")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["active_bases"] == ["mb1", "mb2"] and summary["t1_min_s"] > 0
    plan = Path(summary["selected"]["P1"]["plan"])
    assert main(["-q", "simulate", str(plan), "--out", str(tmp_path / "run.npz")]) == 0
    run = json.loads(capsys.readouterr().out)
    assert run["stop"] == "completed" and run["events"] == []
