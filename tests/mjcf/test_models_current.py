"""The committed models/ are current: regenerating gives the same files, and they
compile to exactly the model the generator builds in memory.

If this fails after a change to the generator or a robot file, run
``make models`` and commit models/.
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.mjcf.files import VIEWER_HOLD, committed_model, static_tensions

ROOT = Path(__file__).resolve().parents[2]
FIX = f"models/ is out of date: run `{mjcf.REGENERATE}` and commit models/"


#: The MuJoCo of the lock (constraints.txt): the committed XML is its writer's text. Other
#: releases write the same model with other attribute spellings, so there the files are
#: compared as compiled models.
LOCKED_MUJOCO = next(line.split("==")[1].strip() for line in (ROOT / "constraints.txt").read_text().splitlines()
                     if line.lower().startswith("mujoco=="))


@pytest.mark.parametrize("name", mjcf.MODEL_ROBOTS)
def test_committed_files_equal_regenerated(name):
    robot, source = mjcf.committed_robot(name)
    folder = mjcf.MODELS_DIR / name
    for fname, text in mjcf.model_files(robot, source).items():
        path = folder / fname
        assert path.is_file(), f"{path} missing; {FIX}"
        if mujoco.__version__ == LOCKED_MUJOCO or not fname.endswith(".xml"):
            assert path.read_text() == text, f"{path} differs; {FIX}"
    if mujoco.__version__ != LOCKED_MUJOCO:
        regenerated = mujoco.MjModel.from_xml_string(mjcf.model_files(robot, source)["scene.xml"].replace(
            f'file="{name}.xml"', f'file="{folder / (name + ".xml")}"'))
        committed = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
        assert mjcf.model_differences(regenerated, committed) == [], FIX


@pytest.mark.parametrize("name", mjcf.MODEL_ROBOTS)
def test_scene_compiles_to_the_in_memory_model(name):
    robot, _ = mjcf.committed_robot(name)
    from_file = mujoco.MjModel.from_xml_path(str(mjcf.MODELS_DIR / name / "scene.xml"))
    assert mjcf.model_differences(from_file, committed_model(robot)) == []
    # ... which is the simulator's model (build_model) plus the keyframe's tensions and the viewer hold.
    sim = mjcf.build_model(robot)
    assert set(mjcf.model_differences(from_file, sim)) <= {"key_ctrl", "eq_data", "eq_active0", "eq_solref",
                                                          "eq_solimp"}
    assert from_file.neq == sim.neq + 1
    # The robot file alone (menagerie layout): the robot without floor, light or overview camera.
    alone = mujoco.MjModel.from_xml_path(str(mjcf.MODELS_DIR / name / f"{name}.xml"))
    assert (alone.nbody, alone.ntendon, alone.nu) == (from_file.nbody, from_file.ntendon, from_file.nu)
    assert mujoco.mj_name2id(alone, mujoco.mjtObj.mjOBJ_GEOM, mjcf.FLOOR_GEOM) == -1


def test_regenerate_command_writes_every_model(tmp_path):
    from mcdpr_sim.cli import main

    assert main(["models", "--out", str(tmp_path)]) == 0
    for name in mjcf.MODEL_ROBOTS:
        for fname in (f"{name}.xml", "scene.xml", "README.md"):
            assert (tmp_path / name / fname).is_file()
            if mujoco.__version__ == LOCKED_MUJOCO or fname == "README.md":
                assert (tmp_path / name / fname).read_text() == (mjcf.MODELS_DIR / name / fname).read_text()


#: How far (m) the platform of a committed scene may move in STAND_S seconds from its keyframe. The
#: measured drift is 0.05-0.55 mm (the contacts settle, the 6-digit tensions of the XML), against
#: 19.6 m of free fall when the keyframe held no tension.
STAND_TOL_M = 1e-3
STAND_S = 2.0


@pytest.mark.parametrize("name", mjcf.MODEL_ROBOTS)
def test_committed_scene_stands(name):
    """Opened as a user would (the committed scene.xml, keyframe ``initial``), the model stands: the
    keyframe's ctrl holds the static tensions and the scene's hold keeps the platform's rotation."""
    robot, _ = mjcf.committed_robot(name)
    m = mujoco.MjModel.from_xml_path(str(mjcf.MODELS_DIR / name / "scene.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, mjcf.INITIAL_KEY))
    idx = mjcf.model_index(m, robot)
    np.testing.assert_allclose(d.ctrl[idx.tension_actuator], static_tensions(robot), rtol=1e-5)
    mujoco.mj_forward(m, d)
    p0 = d.xpos[idx.platform_body].copy()
    moved = 0.0
    for _ in range(int(round(STAND_S / m.opt.timestep))):
        mujoco.mj_step(m, d)
        moved = max(moved, float(np.linalg.norm(d.xpos[idx.platform_body] - p0)))
    assert moved < STAND_TOL_M, f"{name}: the platform moved {moved * 1e3:.2f} mm in {STAND_S} s"
    assert np.all(np.abs(d.qpos[idx.base_qpos[:, 2]]) < 1e-3)          # no base tipped
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, VIEWER_HOLD) >= 0


def test_issue17_robots_are_committed():
    """The six-cable and the two-active-base robots have committed models (issue 17): one tendon and
    one motor per cable, and a drive on each active base."""
    for name in ("six_cables", "two_active"):
        assert name in mjcf.MODEL_ROBOTS
        robot, _ = mjcf.committed_robot(name)
        m = mujoco.MjModel.from_xml_path(str(mjcf.MODELS_DIR / name / "scene.xml"))
        assert m.ntendon == robot.n_cables
        assert m.nu >= robot.n_cables + len(robot.active_bases)
