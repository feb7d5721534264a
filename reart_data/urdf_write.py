"""Writing URDF packages: the URDF text (:func:`urdf_text`) and OBJ mesh files (:func:`write_obj`).

The one writer of both for FAOM's exported packages and SAMERT's physics URDFs. Joints are
:class:`reart_data.model.Joint` (the joint frame in the parent link frame, the axis in the joint
frame, limits); links are :class:`UrdfLink`. Numbers are written with ``repr`` (the shortest
text that reads back to the same float): a URDF read back holds exactly the values written.
Names and paths are XML-escaped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np
import trimesh

from .model import Joint
from .transforms import matrix_to_rpy


@dataclass(frozen=True)
class UrdfInertial:
    """Mass (kg), the inertial frame in the link frame (its origin the centre of mass) and the
    inertia tensor (kg m^2) about the centre of mass in that frame."""

    mass: float
    T_link_inertial: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class UrdfLink:
    """One link to write: its visual and collision mesh files (as the URDF names them: relative to
    the URDF's folder, or absolute) in the link frame, scaled by ``collision_scale`` (None: no
    scale attribute)."""

    name: str
    inertial: UrdfInertial | None = None
    visuals: Sequence[str] = ()
    collisions: Sequence[str] = ()
    collision_scale: float | None = None


def _f(x) -> str:
    return repr(float(x))


def _v(values) -> str:
    return " ".join(_f(x) for x in np.ravel(values))


def _origin(T: np.ndarray) -> str:
    T = np.asarray(T, dtype=float)
    return f'<origin xyz="{_v(T[:3, 3])}" rpy="{_v(matrix_to_rpy(T[:3, :3]))}"/>'


def _link(link: UrdfLink) -> list[str]:
    out = [f"  <link name={quoteattr(link.name)}>"]
    if link.inertial is not None:
        i = link.inertial
        I = np.asarray(i.inertia, dtype=float)
        out += ["    <inertial>", f"      {_origin(i.T_link_inertial)}", f'      <mass value="{_f(i.mass)}"/>',
                f'      <inertia ixx="{_f(I[0, 0])}" ixy="{_f(I[0, 1])}" ixz="{_f(I[0, 2])}" '
                f'iyy="{_f(I[1, 1])}" iyz="{_f(I[1, 2])}" izz="{_f(I[2, 2])}"/>', "    </inertial>"]
    for path in link.visuals:
        out.append(f"    <visual><geometry><mesh filename={quoteattr(str(path))}/></geometry></visual>")
    scale = "" if link.collision_scale is None else f' scale="{_v([link.collision_scale] * 3)}"'
    for path in link.collisions:
        out.append(f"    <collision><geometry><mesh filename={quoteattr(str(path))}{scale}/></geometry>"
                   "</collision>")
    out.append("  </link>")
    return out


def _joint(j: Joint) -> list[str]:
    out = [f'  <joint name={quoteattr(j.name)} type="{j.type}">', f"    {_origin(j.T_parent_joint)}",
           f"    <parent link={quoteattr(j.parent)}/>", f"    <child link={quoteattr(j.child)}/>"]
    if j.type != "fixed":
        out.append(f'    <axis xyz="{_v(j.axis)}"/>')
    if j.type in ("revolute", "prismatic"):
        out.append(f'    <limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="100" velocity="10"/>')
    out.append("  </joint>")
    return out


def urdf_text(name: str, links: Sequence[UrdfLink], joints: Sequence[Joint], comment: str | None = None) -> str:
    """URDF text of a robot: ``links`` then ``joints`` in the order given (the first link is the
    root); ``comment`` (one line) goes after the XML declaration."""
    out = ['<?xml version="1.0"?>']
    if comment:
        out.append(f"<!-- {escape(comment).replace('--', '- -')} -->")
    out.append(f"<robot name={quoteattr(name)}>")
    for link in links:
        out += _link(link)
    for j in joints:
        out += _joint(j)
    out.append("</robot>")
    return "\n".join(out) + "\n"


def write_obj(mesh: trimesh.Trimesh, path: str | Path, appearance: bool = False, digits: int = 8) -> Path:
    """Write ``mesh`` to the OBJ file ``path`` (its folder made) and return the path.

    Geometry only (``appearance=False``): ``v`` lines at full precision (``%.17g``: they read
    back bit for bit) and 1-based ``f`` lines. With ``appearance``: trimesh's exporter with the
    mesh's colours or texture (``<stem>.mtl`` and the texture image beside the OBJ), numbers with
    ``digits`` decimals.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not appearance:
        lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(mesh.vertices, dtype=float).tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces).tolist()]
        path.write_text("\n".join(lines) + "\n")
        return path
    result = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_color=True, include_texture=True,
                                             return_texture=True, mtl_name=f"{path.stem}.mtl", digits=digits)
    text, files = result if isinstance(result, tuple) else (result, {})
    path.write_text(text)
    for fname, data in files.items():
        (path.parent / fname).write_bytes(data)
    return path
