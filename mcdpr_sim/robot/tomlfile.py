"""Reading the project's TOML input files with errors that name the file and the fix."""

from __future__ import annotations

import difflib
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


def check_keys(table, known, where: str, error_cls: type[ValueError]) -> dict:
    """``table`` if it is a table (dict) with no key outside ``known``; else ``error_cls`` naming
    the field path, e.g. ``platform.intertia: unknown key; did you mean 'inertia'? (known: ...)``.

    where: the table's field path ('' for the top level, ``bases[1]`` for an array-of-tables entry).
    """
    if not isinstance(table, dict):
        header = f"[[{where.split('[')[0]}]]" if where.endswith("]") else f"[{where}]"
        raise error_cls(f"{where or 'file'}: expected a table, got {table!r}; write a {header} table")
    names = sorted(known)
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(str(key), names, n=1)
            fix = f"did you mean {close[0]!r}?" if close else "remove it or correct the name"
            raise error_cls(f"{where + '.' if where else ''}{key}: unknown key; {fix} (known: {', '.join(names)})")
    return table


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
