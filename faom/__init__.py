"""FAOM, Fast Articulated Object Modeling: one raw textured scan -> a verified articulated URDF.

The loop (each step is a ``faom`` CLI subcommand over this library):
``init`` (canonical frame) -> ``segment`` (parts) -> ``joint`` (kinematics) -> ``animate`` ->
``check`` -> ``refine`` -> ``export``; ``import-urdf`` brings an existing URDF into a project.

Units and frames: metres and radians (or a model's normalised units where its project says
so); a 4x4 ``T_a_b`` maps b-frame points to frame a. A project's geometry lives in its
*canonical frame* (see :mod:`faom.templates` for the per-category conventions).
"""

from .templates import TEMPLATES, Template, get_template

__all__ = ["TEMPLATES", "Template", "get_template"]
