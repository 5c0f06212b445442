"""mcdpr-sim: validation testbed for planar Mobile Cable-Driven Parallel Robots.

Layers (imports only go downward): ``robot`` (description, TOML files) -> ``analytic``
(W, statics, AWS/ATS, margins) -> ``mjcf`` (the MuJoCo model) -> ``control`` (tension
distribution, controller) -> ``sim`` (closed loop, events, logs) -> ``render`` and
``validation`` -> ``cli`` / ``paper``. The planner (``planners``, top level) sits on
``robot`` and ``analytic``; ``sim`` reads its plan files.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mcdpr-sim")      # one source of truth: pyproject.toml
except PackageNotFoundError:                # run from a source tree without installing
    __version__ = "0+unknown"
