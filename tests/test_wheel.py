"""The wheel installs anywhere: built from this tree, installed into a temporary target,
its ``mcdpr`` runs from a directory outside the repository, finds the shipped robots,
tasks and models inside the package, and writes its outputs under ./renders there."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    # --no-build-isolation: build with this environment's setuptools (no download). An
    # in-tree build/ would keep files of deleted modules and put them in the wheel.
    shutil.rmtree(ROOT / "build", ignore_errors=True)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                    "--wheel-dir", str(tmp / "dist"), str(ROOT)], check=True, capture_output=True, timeout=300)
    shutil.rmtree(ROOT / "build", ignore_errors=True)
    (wheel,) = (tmp / "dist").glob("mcdpr_sim-*.whl")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target",
                    str(tmp / "site"), str(wheel)], check=True, capture_output=True, timeout=300)
    cwd = tmp / "elsewhere"
    cwd.mkdir()
    return wheel, tmp / "site", cwd


def _mcdpr(installed, *args, timeout=600):
    _, site, cwd = installed
    env = dict(os.environ, PYTHONPATH=str(site), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(site / "bin" / "mcdpr"), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_wheel_carries_the_shipped_files(installed):
    wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in (ROOT / "scenarios" / "robots").glob("*.toml"):
        assert f"mcdpr_sim/_data/robots/{f.name}" in names
    assert "mcdpr_sim/_data/tasks/paper_pick_place.toml" in names
    assert "mcdpr_sim/_data/models/planar_fastkit/scene.xml" in names
    assert not any(n.startswith(("tests/", "scenarios/", "benchmarks/")) for n in names)


def test_installed_package_is_the_wheel(installed):
    _, site, cwd = installed
    env = dict(os.environ, PYTHONPATH=str(site))
    p = subprocess.run([sys.executable, "-c", "import mcdpr_sim, mcdpr_sim.robot as r; "
                        "print(mcdpr_sim.__file__); print(r.ROBOTS_DIR); print(mcdpr_sim.__version__)"],
                       cwd=cwd, env=env, capture_output=True, text=True, check=True)
    module, robots, version = p.stdout.split()
    assert module.startswith(str(site)) and robots.startswith(str(site)), p.stdout
    assert version != "0+unknown"


def test_margin_from_outside_the_repo(installed):
    p = _mcdpr(installed, "margin", "--robot", "planar_fastkit", "--rho=0,2", "--pose=1,1,0")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["robot"] == "planar_fastkit"


def test_plan_quick_writes_under_cwd_renders(installed):
    _, _, cwd = installed
    p = _mcdpr(installed, "plan", "--quick")
    assert p.returncode == 0, p.stderr
    assert (cwd / "renders" / "planner" / "plans" / "P1.json").is_file()


def test_models_help_and_version(installed):
    p = _mcdpr(installed, "models", "--help")
    assert p.returncode == 0 and "--out" in p.stdout, p.stderr
    v = _mcdpr(installed, "--version")
    assert v.returncode == 0 and v.stdout.startswith("mcdpr "), v.stderr
