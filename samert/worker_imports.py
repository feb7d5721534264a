"""What a worker process of a job imports as it makes its first sample, imported once by the
fork server of the local workers (``samert.job.worker_context``) so that no worker imports it
again (~1 s of CPU each: numpy, trimesh, pybullet, PyOpenGL, pyrender's platform...).

Importing this makes no GL context and no pybullet connection (each worker makes its own after the
fork). A module that fails to import here is left out: the worker meets the failure again and
reports it as usual.
"""

from __future__ import annotations

import importlib
import logging

log = logging.getLogger(__name__)

MODULES = ("samert.job", "samert.worker", "samert.sample", "samert.placement", "samert.physics",
           "samert.composite", "samert.look", "samert.distractors", "reart_data.distractors",
           "reart_data.render.gl", "shapely", "OpenEXR", "PIL.JpegImagePlugin", "PIL.PngImagePlugin",
           "deflate", "OpenGL.arrays.numpymodule")


def platform_module() -> str:
    """pyrender's module for this process's GL platform (``reart_data.render.context``)."""
    from reart_data.render.context import PLATFORM

    return f"pyrender.platforms.{PLATFORM}"


def import_all() -> None:
    for name in (*MODULES, platform_module()):
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - the worker meets it again and reports it
            log.debug("not imported ahead of the workers: %s", name, exc_info=True)


import_all()
