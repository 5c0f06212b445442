"""Tests mirror the package folders (tests/analytic, tests/mjcf, ...); ``support`` (shared
samplers and robot variants) sits here, importable from every folder."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
