"""Hostile command lines: bad numbers, counts, options and output paths of every command.

Each case must end with exit status 2 and one stderr line naming the input and the fix,
before any heavy work (``no_work`` makes the simulator, renderer, planner, campaign,
paper case and model writer fail the test if they are reached), and must leave the
folder as it was (``snapshot``: an existing file at or near the output path unchanged,
nothing new written, not even an empty folder).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from conftest import snapshot

#: Placeholders in the cases: {plan} a valid plan file, {log} a valid log, {t} the test's folder
#: (cwd) holding: file (a regular file), dir/ (a folder with a file), old.npz, old.mp4.
NUMBERS = [
    ("underscore", ["margin", "--rho=1_0,2", "--pose=1,1,0"], ["--rho", "'1_0,2'"]),
    ("nan", ["margin", "--rho=nan,2", "--pose=1,1,0"], ["--rho", "numbers in m"]),
    ("inf", ["margin", "--rho=0,2", "--pose=1,inf,0"], ["--pose"]),
    ("hex", ["margin", "--rho=0x1,2", "--pose=1,1,0"], ["--rho"]),
    ("overflow", ["margin", "--rho=0,2", "--pose=1,1,1e999"], ["--pose"]),
    ("arabic-digit", ["margin", "--rho=\u0661,2", "--pose=1,1,0"], ["--rho"]),
    ("empty-item", ["margin", "--rho=0,,2", "--pose=1,1,0"], ["--rho"]),
    ("blank", ["margin", "--rho= ", "--pose=1,1,0"], ["--rho"]),
    ("too-few", ["margin", "--rho=0,2", "--pose=1,1"], ["--pose: expected 3"]),
    ("too-many", ["margin", "--rho=0,2", "--pose=1,1,0,0"], ["--pose: expected 3"]),
    ("wrench-count", ["margin", "--rho=0,2", "--pose=1,1,0", "--wrench=0,9.81"], ["--wrench", "N, N, N m"]),
    ("twist-words", ["margin", "--rho=0,2", "--pose=1,1,0", "--twist=a,b,c"], ["--twist", "m/s"]),
    ("empty-wrench", ["margin", "--rho=0,2", "--pose=1,1,0", "--wrench="], ["--wrench"]),
    ("negative-rho", ["margin", "--rho", "-1,2", "--pose", "1,1,0"], ["--rho=-1,2"]),
    ("negative-pose", ["margin", "--rho", "0,2", "--pose", "-1,1,0"], ["--pose=-1,1,0"]),
    ("negative-wrench", ["margin", "--rho=0,2", "--pose=1,1,0", "--wrench", "-5,0,0"], ["--wrench=-5,0,0"]),
    ("abbreviated", ["margin", "--rh", "-1,2", "--pose", "1,1,0"], ["--rho=-1,2"]),
    ("missing-required", ["margin", "--rho=0,2"], ["required", "--pose", "--help"]),
    ("value-at-end", ["margin", "--pose=1,1,0", "--rho"], ["--rho=VALUE"]),
]

COUNTS_AND_OPTIONS = [
    ("workers-0", ["validate", "--workers", "0"], ["--workers", ">= 1"]),
    ("workers-negative", ["validate", "--workers", "-3"], ["--workers", "'-3'"]),
    ("workers-fraction", ["validate", "--workers", "2.5"], ["--workers"]),
    ("workers-word", ["validate", "--workers", "many"], ["--workers"]),
    ("workers-empty", ["validate", "--workers="], ["--workers"]),
    ("gl-choice", ["render", "{log}", "--gl", "vulkan"], ["--gl", "invalid choice"]),
    ("unknown-command", ["fly"], ["invalid choice", "'fly'"]),
    ("unknown-option", ["margin", "--rho=0,2", "--pose=1,1,0", "--speed=3"], ["unrecognized", "--speed"]),
    ("unknown-robot", ["margin", "--robot", "nope", "--rho=0,2", "--pose=1,1,0"], ["unknown robot 'nope'"]),
    ("missing-robot-file", ["simulate", "{plan}", "--robot", "{t}/none.toml"], ["no such robot file"]),
    ("missing-plan", ["simulate", "{t}/none.json", "--out", "{t}/run.npz"], ["no such plan file"]),
    ("plan-is-a-folder", ["simulate", "{t}/dir", "--out", "{t}/run.npz"], ["no such plan file"]),
    ("log-onto-the-plan", ["simulate", "{t}/old.npz", "--out", "{t}/old.npz"], ["is the plan file itself"]),
]

OUTPUTS = [
    # simulate --out (a log file)
    ("sim-out-folder", ["simulate", "{plan}", "--out", "{t}/dir"], ["--out", "is a folder", "dir/out.npz"]),
    ("sim-out-under-file", ["simulate", "{plan}", "--out", "{t}/file/run.npz"], ["--out", "which is a file"]),
    ("sim-out-proc", ["simulate", "{plan}", "--out", "/proc/x.npz"], ["--out", "cannot create files in /proc"]),
    ("sim-out-empty", ["simulate", "{plan}", "--out", ""], ["--out: empty path"]),
    ("sim-out-suffix", ["simulate", "{plan}", "--out", "{t}/file"], ["--out", "expected a .npz"]),
    ("sim-out-slash", ["simulate", "{plan}", "--out", "{t}/new/"], ["--out", "names a folder"]),
    ("sim-out-device", ["simulate", "{plan}", "--out", "/dev/null"], ["--out", "not a regular file"]),
    ("sim-out-nul", ["simulate", "{plan}", "--out", "{t}/a\x00b.npz"], ["--out", "NUL"]),
    ("sim-out-long", ["simulate", "{plan}", "--out", "{t}/" + "x" * 300 + ".npz"], ["--out", "255 bytes"]),
    # simulate --video
    ("sim-video-folder", ["simulate", "{plan}", "--out", "{t}/run.npz", "--video", "{t}/dir"], ["--video", "folder"]),
    ("sim-video-empty", ["simulate", "{plan}", "--out", "{t}/run.npz", "--video", ""], ["--video: empty path"]),
    ("sim-video-under-file", ["simulate", "{plan}", "--out", "{t}/run.npz", "--video", "{t}/file/v.mp4"],
     ["--video", "which is a file"]),
    ("sim-video-suffix", ["simulate", "{plan}", "--out", "{t}/run.npz", "--video", "{t}/v.avi"],
     ["--video", "expected a .mp4"]),
    ("sim-video-proc", ["simulate", "{plan}", "--out", "{t}/run.npz", "--video", "/proc/v.mp4"],
     ["--video", "/proc"]),
    # render --out (a video; its still beside it)
    ("render-out-folder", ["render", "{log}", "--out", "{t}/dir"], ["--out", "is a folder"]),
    ("render-out-under-file", ["render", "{log}", "--out", "{t}/file/v.mp4"], ["--out", "which is a file"]),
    ("render-out-empty", ["render", "{log}", "--out", ""], ["--out: empty path"]),
    ("render-out-suffix", ["render", "{log}", "--out", "{t}/v.gif"], ["--out", "expected a .mp4"]),
    ("render-out-proc", ["render", "{log}", "--out", "/proc/v.mp4"], ["--out", "/proc"]),
    ("render-still-folder", ["render", "{log}", "--out", "{t}/still.mp4"], ["still", "is a folder"]),
    ("render-onto-the-log", ["render", "{t}/log.mp4"], ["is the log itself"]),
    # folders: plan, validate, paper, models
    ("plan-out-file", ["plan", "--out", "{t}/file"], ["--out", "is a file, not a folder"]),
    ("plan-out-empty", ["plan", "--out", ""], ["--out: empty path"]),
    ("plan-out-under-file", ["plan", "--out", "{t}/file/planner"], ["--out", "which is a file"]),
    ("plan-out-proc", ["plan", "--out", "/proc/planner"], ["--out", "/proc"]),
    ("validate-out-file", ["validate", "--out", "{t}/old.npz"], ["--out", "is a file"]),
    ("validate-out-empty", ["validate", "--out", ""], ["--out: empty path"]),
    ("validate-out-under-file", ["validate", "--out", "{t}/file/v"], ["--out", "which is a file"]),
    ("paper-out-file", ["paper", "--out", "{t}/file", "--no-render"], ["--out", "is a file"]),
    ("paper-out-empty", ["paper", "--out", "", "--no-render"], ["--out: empty path"]),
    ("paper-out-proc", ["paper", "--out", "/proc/paper", "--no-render"], ["--out", "/proc"]),
    ("models-out-file", ["models", "--out", "{t}/file"], ["--out", "is a file"]),
    ("models-out-under-file", ["models", "--out", "{t}/file/m"], ["--out", "which is a file"]),
    # The plan's robot (planar_fastkit) has no friction coefficients: friction holds cannot be asked.
    ("simulate-bases-friction-without-mu", ["simulate", "{plan}", "--bases", "friction"],
     ["bases[0].friction", "no friction coefficient"]),
    ("simulate-bases-unknown", ["simulate", "{plan}", "--bases", "glue"], ["--bases", "invalid choice"]),
]


def _refuse(*_a, **_k):
    raise AssertionError("heavy work started before the input was refused")


@pytest.fixture
def no_work(monkeypatch):
    """Every heavy entry point the commands call fails the test if it is reached."""
    import planners.__main__
    from mcdpr_sim import mjcf, paper, validation
    from mcdpr_sim.render import replay
    from mcdpr_sim.sim import runner

    for mod, name in ((runner, "run_plan"), (replay, "render_run"), (planners.__main__, "main"),
                      (paper, "run_paper"), (validation, "run_campaign"), (mjcf, "regenerate_models")):
        monkeypatch.setattr(mod, name, _refuse)


def _folder(tmp: Path, log_file: Path) -> None:
    (tmp / "file").write_text("precious\n")
    (tmp / "dir").mkdir()
    (tmp / "dir" / "inside.txt").write_text("inside\n")
    (tmp / "still.png").mkdir()                    # where render --out still.mp4 puts its still
    (tmp / "old.npz").write_bytes(b"an earlier log")
    (tmp / "old.mp4").write_bytes(b"an earlier video")
    (tmp / "log.mp4").write_bytes(log_file.read_bytes())   # a log whose default video is itself


def _tree(folder: Path) -> list[str]:
    """Every path under folder, folders included (an error must not even leave an empty folder)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _argv(template, **kw) -> list[str]:
    return [a.format(**kw) if "{" in a else a for a in template]


CASES = NUMBERS + COUNTS_AND_OPTIONS + OUTPUTS


@pytest.mark.parametrize("argv, needles", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_hostile_command_line(hostile, no_work, tmp_path, plan_file, log_file, argv, needles):
    _folder(tmp_path, log_file)
    before, tree = snapshot(tmp_path), _tree(tmp_path)
    out = hostile(_argv(argv, plan=plan_file, log=log_file, t=tmp_path))
    out.assert_clean_error(*needles)
    assert out.out == ""
    assert snapshot(tmp_path) == before and _tree(tmp_path) == tree


def test_case_count():
    assert len(CASES) >= 40


def test_quick_says_what_it_replaces(hostile, monkeypatch, tmp_path):
    """--quick replaces the task's grid steps: one notice line on stderr, not an error."""
    import planners.__main__

    seen = []
    monkeypatch.setattr(planners.__main__, "main", lambda argv: seen.append(argv) or 0)
    out = hostile(["plan", "--quick", "--out", tmp_path / "planner"])
    lines = [ln for ln in out.err.splitlines() if ln.strip()]
    assert out.rc == 0 and len(lines) == 1, out.err
    assert "--quick" in lines[0] and "rho_step" in lines[0] and "t_step" in lines[0] and "error" not in lines[0]
    assert seen and "--quick" in seen[0]
    out = hostile(["plan", "--out", tmp_path / "planner"])
    assert out.rc == 0 and out.err.strip() == ""


def test_output_pipe_name_is_a_plain_file(tmp_path):
    """pipe:1.mp4 is a file of that name beside the cwd, never ffmpeg's pipe protocol."""
    from mcdpr_sim.cli import _output_path

    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        p = _output_path("pipe:1.mp4", "--video", ".mp4")
    finally:
        os.chdir(cwd)
    assert p.is_absolute() and p == tmp_path / "pipe:1.mp4"
    assert list(tmp_path.iterdir()) == []            # the writability probe leaves nothing


def test_a_failed_log_write_keeps_the_run(hostile, monkeypatch, tmp_path, plan_file):
    """The output folder vanishes during the run: the log is saved elsewhere and the line says where."""
    from mcdpr_sim.sim import runner

    out_dir = tmp_path / "gone"
    out_dir.mkdir()
    real = runner.run_plan

    def run_then_remove(*a, **k):
        res = real(*a, **k)
        out_dir.rmdir()
        (tmp_path / "gone").write_text("now a file")     # writing gone/run.npz fails
        return res

    monkeypatch.setattr(runner, "run_plan", run_then_remove)
    out = hostile(["simulate", plan_file, "--out", out_dir / "run.npz"])
    out.assert_clean_error("could not be written", "saved at")
    saved = Path(out.err.split("saved at ")[1].split(" instead")[0])
    try:
        from mcdpr_sim.sim.logs import read_log
        header, arrays = read_log(saved)
        assert header["n_steps"] == len(arrays["time"]) > 0
    finally:
        saved.unlink(missing_ok=True)
