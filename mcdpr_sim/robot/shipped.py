"""Files shipped with mcdpr-sim: example robots, tasks and the committed MuJoCo models.

In the repository they live in ``scenarios/robots``, ``scenarios/tasks`` and ``models/``;
the wheel carries the same files as package data under ``mcdpr_sim/_data/`` (mapped in
``pyproject.toml``). ``shipped_dir`` finds them either way: the package's own data
(``importlib.resources``) when installed from a wheel, the repository when the package
runs from a source checkout (an editable install).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

#: Where each kind of shipped file lives in the repository (relative to its root).
SOURCE_DIRS = {"robots": Path("scenarios/robots"), "tasks": Path("scenarios/tasks"), "models": Path("models")}

_REPO_ROOT = Path(__file__).resolve().parents[2]


def shipped_dir(kind: str) -> Path:
    """The folder of shipped ``kind`` files ('robots', 'tasks' or 'models')."""
    if kind not in SOURCE_DIRS:
        raise ValueError(f"kind must be one of {sorted(SOURCE_DIRS)}, got {kind!r}")
    packaged = Path(str(files("mcdpr_sim") / "_data" / kind))
    return packaged if packaged.is_dir() else _REPO_ROOT / SOURCE_DIRS[kind]


ROBOTS_DIR = shipped_dir("robots")
TASKS_DIR = shipped_dir("tasks")
MODELS_DIR = shipped_dir("models")
