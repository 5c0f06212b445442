"""The committed models/ are current: regenerating gives the same files, and they
compile to exactly the model the generator builds in memory.

If this fails after a change to the generator or a robot file, run
``make models`` and commit models/.
"""

from pathlib import Path

import mujoco
import pytest

from mcdpr_sim import mjcf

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
    assert mjcf.model_differences(from_file, mjcf.build_model(robot)) == []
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
