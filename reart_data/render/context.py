"""Headless OpenGL platform choice: EGL (default; uses a GPU where one exists) or OSMesa.

The platform is chosen once per process, before PyOpenGL is imported, from the setting
``REART_GL_PLATFORM`` (``egl`` | ``osmesa``; unset: EGL if its libraries load, else OSMesa).
PyOpenGL reads ``PYOPENGL_PLATFORM`` at import, so this module must be imported first
(``reart_data.render`` does so).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os

from ..errors import RenderSetupError

log = logging.getLogger(__name__)

# The Debian packages that provide each platform (scripts/install-system-deps.sh installs them).
PLATFORM_PACKAGES = {"egl": "libegl1 libegl-mesa0 libgl1-mesa-dri", "osmesa": "libosmesa6"}
_LIBS = {"egl": ("EGL", "libEGL.so.1"), "osmesa": ("OSMesa", "libOSMesa.so.8")}


def _loads(platform: str) -> bool:
    name, soname = _LIBS[platform]
    for candidate in (soname, ctypes.util.find_library(name)):
        if not candidate:
            continue
        try:
            ctypes.CDLL(candidate)
            return True
        except OSError:
            continue
    return False


def choose_platform() -> str:
    """The GL platform for this process; sets ``PYOPENGL_PLATFORM`` accordingly."""
    wanted = os.environ.get("REART_GL_PLATFORM", "").strip().lower()
    current = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if wanted and wanted not in PLATFORM_PACKAGES:
        raise RenderSetupError(f"REART_GL_PLATFORM={wanted!r}: expected 'egl' or 'osmesa'")
    if not wanted and current in PLATFORM_PACKAGES:
        wanted = current
    candidates = [wanted] if wanted else ["egl", "osmesa"]
    for platform in candidates:
        if _loads(platform):
            os.environ["PYOPENGL_PLATFORM"] = platform
            return platform
    need = " or ".join(f"{p.upper()} (Debian: {PLATFORM_PACKAGES[p]})" for p in candidates)
    raise RenderSetupError(
        f"no headless OpenGL platform: install {need}, e.g. run scripts/install-system-deps.sh"
    )


PLATFORM = choose_platform()


def create_platform(width: int, height: int):
    """A pyrender platform object (``init_context``/``make_current``/``delete_context``)."""
    try:
        if PLATFORM == "egl":
            from pyrender.platforms import egl

            device = None
            gpu = os.environ.get("REART_EGL_DEVICE", "")
            if gpu:
                device = egl.get_device_by_index(int(gpu))
            platform = egl.EGLPlatform(width, height, device=device)
        else:
            from pyrender.platforms.osmesa import OSMesaPlatform

            platform = OSMesaPlatform(width, height)
        platform.init_context()
        platform.make_current()
    except Exception as e:  # a context that cannot be made is a set-up problem, said in one line
        raise RenderSetupError(
            f"cannot create a {PLATFORM.upper()} OpenGL context ({type(e).__name__}: {e}); "
            f"Debian packages: {PLATFORM_PACKAGES[PLATFORM]}"
        ) from None
    return platform


def release_platform(platform) -> None:
    """Destroy a platform's context. For EGL the display is left initialised: all contexts in the
    process share it, and pyrender's own ``delete_context`` (``eglTerminate``) would break the others."""
    if PLATFORM == "egl":
        from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglDestroyContext, eglMakeCurrent

        if platform._egl_context is not None:
            eglMakeCurrent(platform._egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)
            eglDestroyContext(platform._egl_display, platform._egl_context)
            platform._egl_context = None
        platform._egl_display = None  # disarms Platform.__del__ -> delete_context -> eglTerminate
    else:
        platform.delete_context()
