"""Engine-independent checks of how far meshes interpenetrate (no physics engine involved):
:func:`penetration_depth` between two triangle meshes, :func:`box_penetration` of a mesh into a
box, both in the meshes' common frame and units; :class:`MeshProbe` answers distance, inside and
crossing queries on one mesh. The convex pieces physics simulates with are
:mod:`reart_data.collision`'s.
"""

from __future__ import annotations

import numpy as np
import trimesh

from reart_data.transforms import invert

# ------------------------------------------------------------------------------------- checks

def surface_points(mesh: trimesh.Trimesh, spacing: float, seed: int = 0, max_points: int = 200000
                   ) -> np.ndarray:
    """(N, 3) the mesh's vertices plus area-uniform samples about ``spacing`` apart (mesh units)."""
    n = int(np.clip(mesh.area / max(spacing, 1e-12) ** 2, 0, max_points))
    pts = [np.asarray(mesh.vertices, dtype=float)]
    if n > 0:
        pts.append(trimesh.sample.sample_surface(mesh, n, seed=seed)[0])
    return np.concatenate(pts)


def solid_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as a solid for inside tests: double-sided faces (the same triangle twice, opposite
    orientations, as PartNet-Mobility ships them: their winding numbers cancel to 0 everywhere)
    kept once, and every connected body's faces oriented consistently, outward where the body
    encloses a volume. Same surface, same frame."""
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), process=False)
    m.merge_vertices()
    _, keep = np.unique(np.sort(m.faces, axis=1), axis=0, return_index=True)
    m = trimesh.Trimesh(m.vertices, m.faces[np.sort(keep)], process=False)
    m.update_faces(m.nondegenerate_faces())
    trimesh.repair.fix_normals(m, multibody=True)
    return m


def winding_number(mesh: trimesh.Trimesh, points: np.ndarray, chunk: int = 500_000) -> np.ndarray:
    """Generalised winding number of ``mesh`` at ``points`` (Jacobson et al. 2013): ~1 inside a
    closed, outward-oriented mesh, ~0 outside; robust to small holes and open seams. Use a
    :func:`solid_mesh` (double-sided faces cancel)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    tri = np.asarray(mesh.triangles, dtype=float)
    out = np.zeros(len(points))
    step = max(1, chunk // max(len(tri), 1))
    for s in range(0, len(points), step):
        p = points[s:s + step]
        a = tri[None, :, 0, :] - p[:, None, :]
        b = tri[None, :, 1, :] - p[:, None, :]
        c = tri[None, :, 2, :] - p[:, None, :]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ijk,ijk->ij", a, b) * lc + np.einsum("ijk,ijk->ij", b, c) * la
               + np.einsum("ijk,ijk->ij", c, a) * lb)
        out[s:s + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


class MeshProbe:
    """Queries against one triangle mesh: unsigned distance (open3d ray casting scene), inside
    (winding number > 0.5 in magnitude), and surface crossing tests (python-fcl BVH).

    ``solid`` (default: :func:`solid_mesh` of ``mesh``) is what the inside test uses; pass one
    built per rigid part when the mesh joins several bodies that were oriented separately.
    """

    def __init__(self, mesh: trimesh.Trimesh, solid: trimesh.Trimesh | None = None):
        import open3d as o3d

        self.mesh = mesh
        self.solid = solid if solid is not None else solid_mesh(mesh)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                                  o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
        self.bounds = np.asarray(mesh.bounds, dtype=float)
        self._fcl = None

    @property
    def fcl_object(self):
        """The mesh as a python-fcl collision object (BVH), built once."""
        if self._fcl is None:
            import fcl

            m = fcl.BVHModel()
            m.beginModel(len(self.mesh.vertices), len(self.mesh.faces))
            m.addSubModel(np.asarray(self.mesh.vertices, dtype=float),
                          np.asarray(self.mesh.faces, dtype=np.int32))
            m.endModel()
            self._fcl = fcl.CollisionObject(m, fcl.Transform())
        return self._fcl

    def crosses(self, other) -> bool:
        """Whether this surface and another probe's surface (or a python-fcl object) intersect."""
        import fcl

        obj = other.fcl_object if isinstance(other, MeshProbe) else other
        return fcl.collide(self.fcl_object, obj, fcl.CollisionRequest()) > 0

    def clearance(self, other) -> float:
        """Smallest distance between this surface and another probe's surface (or a python-fcl
        object); 0 when they cross."""
        import fcl

        obj = other.fcl_object if isinstance(other, MeshProbe) else other
        return max(0.0, float(fcl.distance(self.fcl_object, obj, fcl.DistanceRequest())))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance of (N, 3) points to the surface (float32 precision)."""
        import open3d as o3d

        q = o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        return self._scene.compute_distance(q).numpy().astype(float)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether points lie inside (winding number > 0.5)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(points) == 0:
            return np.zeros(0, bool)
        return np.abs(winding_number(self.solid, points)) > 0.5

    def depth_of(self, points: np.ndarray, reach: float, floor: float = 0.0) -> float:
        """Largest distance to the surface of those points that lie inside and within ``reach`` of
        the surface (``floor`` when none is deeper than it)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        lo, hi = self.bounds[0] - reach, self.bounds[1] + reach
        cand = points[np.all((points >= lo) & (points <= hi), axis=1)]
        if not len(cand):
            return floor
        d = self.distance(cand)
        sel = (d <= reach) & (d > floor)
        cand, d = cand[sel], d[sel]
        order = np.argsort(-d, kind="stable")      # deepest first: the first inside point wins
        for s in range(0, len(order), 256):
            idx = order[s:s + 256]
            inside = self.inside(cand[idx])
            if inside.any():
                return max(floor, float(d[idx][inside].max()))
        return floor


def penetration_depth(a: trimesh.Trimesh, b: trimesh.Trimesh, spacing: float, reach: float,
                      probes: tuple[MeshProbe, MeshProbe] | None = None,
                      points: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """How deep two triangle meshes (same frame and units) interpenetrate; 0 when they do not.

    The depth is the largest distance, to the other mesh's surface, of a surface point of one
    mesh (its vertices and samples ``spacing`` apart) that lies inside the other (winding number
    > 0.5); both ways. Only points within ``reach`` of the other surface are examined: deeper
    penetrations pass through every smaller depth, so they are found too, and reported as at
    least ``reach``. No physics engine is involved: the surfaces are first tested for crossing with
    python-fcl (BVH against BVH); surfaces that do not cross give 0 unless one mesh lies inside
    the other.
    """
    lo = np.maximum(a.bounds[0], b.bounds[0])
    hi = np.minimum(a.bounds[1], b.bounds[1])
    if np.any(lo > hi):
        return 0.0
    pa, pb = probes or (MeshProbe(a), MeshProbe(b))
    if not pa.crosses(pb):
        # disjoint surfaces: either apart, or one inside the other (a vertex tells)
        if pb.inside(a.vertices[:1]).any():
            return float(pb.distance(a.vertices).max())
        if pa.inside(b.vertices[:1]).any():
            return float(pa.distance(b.vertices).max())
        return 0.0
    sa, sb = points or (surface_points(a, spacing), surface_points(b, spacing))
    depth = pb.depth_of(sa, reach)
    return pa.depth_of(sb, reach, floor=depth)


def box_penetration(probe: MeshProbe, points: np.ndarray, T_frame_box: np.ndarray, extents: np.ndarray,
                    spacing: float, reach: float) -> float:
    """How deep a mesh and a solid box interpenetrate; 0 when they do not.

    ``probe`` is the mesh and ``points`` its surface points (same frame); the box has full
    ``extents`` (3,) and centre pose ``T_frame_box``. The depth is the larger of: the deepest mesh
    point inside the box (distance to the box's faces, exact), and the deepest point of the box's
    surface (sampled ``spacing`` apart) inside the mesh (a box corner pushed into a large flat
    face has no mesh point inside the box). Surfaces that do not cross (python-fcl) give 0 unless
    one lies inside the other.
    """
    import fcl

    T_frame_box = np.asarray(T_frame_box, dtype=float)
    extents = np.asarray(extents, dtype=float)
    box = trimesh.creation.box(extents, transform=T_frame_box)
    lo = np.maximum(box.bounds[0], probe.bounds[0])
    hi = np.minimum(box.bounds[1], probe.bounds[1])
    if np.any(lo > hi):
        return 0.0
    T_inv = invert(T_frame_box)
    q = np.asarray(points, dtype=float) @ T_inv[:3, :3].T + T_inv[:3, 3]
    slack = extents / 2.0 - np.abs(q)
    inside = np.all(slack > 0, axis=1)
    fbox = fcl.CollisionObject(fcl.Box(*extents), fcl.Transform(T_frame_box[:3, :3], T_frame_box[:3, 3]))
    if not probe.crosses(fbox):
        if inside.all():                       # the mesh lies inside the box
            return float(slack.min(axis=1).max())
        if probe.inside(T_frame_box[:3, 3]).any():  # the box lies inside the mesh
            return float(probe.distance(box.vertices).max())
        return 0.0
    depth = float(slack[inside].min(axis=1).max()) if inside.any() else 0.0
    return probe.depth_of(surface_points(box, spacing), reach, floor=depth)

