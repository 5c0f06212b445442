"""Off-screen OpenGL backends: which system libraries each needs, checked without mujoco.

``import mujoco`` with ``MUJOCO_GL=egl`` or ``osmesa`` fails deep inside PyOpenGL when
that backend's library is missing; ``check_requested_backend`` turns that into one
line naming the Debian package, before mujoco is imported.
"""

from __future__ import annotations

import ctypes
import os

#: Off-screen GL backends, in the order ``auto`` tries them.
BACKENDS = ("egl", "osmesa")

#: Debian/Ubuntu packages each backend needs at run time.
SYSTEM_PACKAGES = {
    "egl": ("libegl1", "libegl-mesa0", "libgl1-mesa-dri"),
    "osmesa": ("libosmesa6",),
}

#: Shared libraries each backend loads (any one of each group).
LIBRARIES = {
    "egl": (("libEGL.so.1", "libEGL.so"), ("libGL.so.1", "libOpenGL.so.0", "libGL.so")),
    "osmesa": (("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"),),
}


class GLBackendMissing(RuntimeError):
    """The requested GL backend's system library is missing; the message has the fix."""


def missing_libraries(backend: str) -> list[str]:
    """The shared libraries of ``backend`` that cannot be loaded here ([] when all load)."""
    out = []
    for group in LIBRARIES[backend]:
        for name in group:
            try:
                ctypes.CDLL(name)
                break
            except OSError:
                continue
        else:
            out.append(group[0])
    return out


def install_hint(backend: str) -> str:
    """The fix for a missing backend, e.g. ``apt-get install -y libosmesa6``."""
    return "apt-get install -y " + " ".join(SYSTEM_PACKAGES[backend])


def check_requested_backend(environ=os.environ) -> None:
    """Raise GLBackendMissing if ``MUJOCO_GL`` names egl/osmesa and its library is missing."""
    backend = environ.get("MUJOCO_GL", "").lower()
    if backend in BACKENDS:
        missing = missing_libraries(backend)
        if missing:
            raise GLBackendMissing(f"MUJOCO_GL={backend} but {', '.join(missing)} is missing; fix: "
                                   f"{install_hint(backend)} (Debian/Ubuntu), or set MUJOCO_GL to the other "
                                   f"backend ({' or '.join(b for b in BACKENDS if b != backend)})")
