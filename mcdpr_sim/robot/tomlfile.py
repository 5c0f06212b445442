"""Reading the project's TOML input files with errors that name the file and the fix."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Callable, TypeVar

T = TypeVar("T")


def read_toml(path: str | Path, error: type[ValueError], kind: str, example: str) -> dict:
    """Parsed TOML of ``path``; ``error`` (e.g. RobotFileError) if it is missing or not TOML.

    kind: what the file is ("robot", "task"), example: a path to suggest.
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such {kind} file; give the path of a .toml {kind} file (e.g. {example})")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc}); fix the syntax at that line") from None


def load_toml(path: str | Path, error: type[ValueError], kind: str, example: str,
              from_dict: Callable[..., T]) -> T:
    """``from_dict(data, source=path)`` of the file's TOML; its ``error`` gets the path as prefix."""
    data = read_toml(path, error, kind, example)
    try:
        return from_dict(data, source=str(path))
    except error as exc:
        raise error(f"{path}: {exc}") from None


def checked_number(v, name: str, error: type[ValueError], *, minimum: float | None = None,
                   strictly: bool = False) -> float:
    """``v`` as a float if it is a finite number (>= or, ``strictly``, > ``minimum``); else
    ``error("<name>: <problem>; <fix>")``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise error(f"{name}: expected a finite number, got {v!r}; write a number in SI units")
    if minimum is not None and (v < minimum or (strictly and v == minimum)):
        rel = ">" if strictly else ">="
        raise error(f"{name}: must be {rel} {minimum}, got {v}; use a value {rel} {minimum}")
    return float(v)
