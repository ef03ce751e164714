"""The OpenGL back-end of ``mujoco.Renderer`` on a machine without a display, chosen before MuJoCo loads.

MuJoCo's Python bindings read ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and load that platform's
library then: with ``MUJOCO_GL=osmesa`` and no libOSMesa on the machine, ``import mujoco`` itself fails
(measured with mujoco 3.17.0: an ``AttributeError`` deep inside PyOpenGL). So the variable is set only here,
only for rendering, and only after the library is found: nothing else in the project needs OpenGL.

Back-ends (Linux; Debian/Ubuntu package names):

- ``egl`` (default): headless EGL with Mesa's software rasteriser; ``libegl1 libegl-mesa0 libgl1-mesa-dri``.
- ``osmesa``: Mesa's off-screen library; ``libosmesa6``.
- ``glfw``: a window system (a desktop session with ``DISPLAY`` set).
"""

from __future__ import annotations

import ctypes.util
import os
import sys

from crane_mjx.errors import UserError

# MUJOCO_GL value -> (library that must be loadable, packages that provide it)
PACKAGES = {
    "egl": ("EGL", "libegl1 libegl-mesa0 libgl1-mesa-dri"),
    "osmesa": ("OSMesa", "libosmesa6"),
}
DEFAULT = "egl"


class RenderSetupError(UserError):
    """Rendering cannot start on this machine (a system library or an import order); the text says what to do."""


def install_hint(backend: str) -> str:
    packages = PACKAGES.get(backend, PACKAGES[DEFAULT])[1]
    return f"apt-get install {packages}"


def prepare() -> str:
    """Choose the back-end (``MUJOCO_GL`` if set, else ``egl``) and check its library; call before ``import mujoco``.

    Returns the back-end's name; raises RenderSetupError with one line naming the missing package."""
    backend = os.environ.get("MUJOCO_GL", "").strip().lower() or DEFAULT
    if "mujoco" in sys.modules:
        return _check_loaded(backend)
    if backend in PACKAGES:
        library, packages = PACKAGES[backend]
        if ctypes.util.find_library(library) is None:
            raise RenderSetupError(
                f"rendering with MUJOCO_GL={backend} needs the system library lib{library}, "
                f"which is not installed: apt-get install {packages} (Debian/Ubuntu)"
            )
    os.environ["MUJOCO_GL"] = backend
    return backend


def _check_loaded(backend: str) -> str:
    """mujoco is already imported (a notebook, a test process): its GL back-end was fixed then."""
    import mujoco

    context = getattr(mujoco, "GLContext", None)
    module = getattr(context, "__module__", "") or ""
    chosen = next((name for name in ("egl", "osmesa", "glfw") if f".{name}" in module or module.endswith(name)), None)
    if chosen is None:
        raise RenderSetupError(
            f"mujoco was imported without a usable OpenGL back-end (MUJOCO_GL={backend or 'unset'}); "
            f"set MUJOCO_GL=egl before the first import of mujoco ({install_hint('egl')})"
        )
    if chosen == "glfw" and not os.environ.get("DISPLAY"):
        raise RenderSetupError(
            "mujoco was imported before MUJOCO_GL was set and there is no display: set "
            "os.environ['MUJOCO_GL'] = 'egl' before the first import of mujoco (or of crane_mjx.sim)"
        )
    return chosen


def open_renderer(model, height: int, width: int, backend: str):
    """``mujoco.Renderer`` for ``model``, or RenderSetupError naming the packages if the GL context fails."""
    import mujoco

    if not hasattr(mujoco, "Renderer"):
        raise RenderSetupError(
            f"mujoco has no Renderer here (its OpenGL back-end {backend} did not load): {install_hint(backend)}"
        )
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise RenderSetupError(
            f"could not open an OpenGL context with MUJOCO_GL={backend} ({first}): {install_hint(backend)}"
        ) from err
