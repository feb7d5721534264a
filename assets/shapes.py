"""Procedural articulated objects for the bundled assets: parametric solids with bevels and colours.

Every builder returns a :class:`ModelSpec`: the parts as closed, vertex-coloured triangle meshes
and the *true* joints, all in the MODEL frame at the rest state. Model frame (metres): z up,
x towards the object's front (a drawer's pull, a stapler's and a cutter's nose, a scissors' tips),
y to its left; the object stands on z = 0 (scissors lie on their handles) and is centred in x, y
roughly on its footprint. Rest state = every joint at 0: box lid and stapler closed, cutter blade
retracted, drawers shut, scissors closed.

Solids are made with manifold3d (exact CSG, watertight output): rounded boxes are hulls of eight
spheres, bevelled prisms hulls of an inset and a full extrusion. Each primitive carries an RGB
colour as a vertex property, which CSG keeps on the faces that come from it (a cavity takes the
colour of the solid cut away). Clearances between parts (metres) are built in, so the true joints
sweep without interpenetration: ``GAP`` between parts that face each other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import manifold3d as mf
import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

# A joint in the MODEL frame at rest: ``origin`` a point on the axis (metres), ``axis`` a unit
# direction; positive states open (radians for revolute, metres for prismatic). FAOM's annotation
# joint, the form the build hands to FAOM.
from faom.project import JointSpec

GAP = 0.001          # metres between parts that face each other
SMOOTH_DEG = 50.0    # faces meeting at less than this are shaded smooth (bevels), more: a crisp edge
SEG = 8              # segments of a bevel sphere (a 45 degree step)

Color = tuple[int, int, int]


@dataclass
class ModelSpec:
    """One procedural model: parts (name -> mesh, MODEL frame, rest state) and true joints."""

    model_id: str
    category: str
    description: str
    parts: dict[str, trimesh.Trimesh]
    joints: list[JointSpec]
    params: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------------- primitives

def _rgb(c: Color) -> list[float]:
    return [v / 255.0 for v in c]


def paint(m: mf.Manifold, color: Color) -> mf.Manifold:
    """The solid with every vertex coloured ``color`` (RGB 0-255) as properties 3..5."""
    rgb = _rgb(color)
    return m.set_properties(3, lambda _p, _old: rgb)


def rbox(size: Sequence[float], r: float, color: Color, center: Sequence[float] = (0, 0, 0)) -> mf.Manifold:
    """Box of ``size`` (x, y, z metres) centred at ``center`` with edges rounded to radius ``r``."""
    sx, sy, sz = (float(v) / 2 for v in size)
    r = min(float(r), sx, sy, sz)
    if r <= 1e-5:
        m = mf.Manifold.cube([2 * sx, 2 * sy, 2 * sz], True)
    else:
        ball = mf.Manifold.sphere(r, SEG * 2)
        m = mf.Manifold.batch_hull([ball.translate([x * (sx - r), y * (sy - r), z * (sz - r)])
                                    for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return paint(m.translate(list(center)), color)


def box(lo: Sequence[float], hi: Sequence[float], color: Color, r: float = 0.0) -> mf.Manifold:
    """Box spanning ``lo`` .. ``hi`` (metres), edges rounded to ``r``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return rbox(hi - lo, r, color, (lo + hi) / 2)


def cylinder(radius: float, p0: Sequence[float], p1: Sequence[float], color: Color, seg: int = 24,
             radius1: float | None = None) -> mf.Manifold:
    """Cylinder (or cone frustum to ``radius1``) from point ``p0`` to ``p1`` (metres)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    h = float(np.linalg.norm(d))
    m = mf.Manifold.cylinder(h, radius, radius if radius1 is None else radius1, seg)
    z = d / h
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.column_stack([x, y, z, p0])  # 3x4: local z along the segment
    return paint(m.transform(T), color)


def prism(poly_xy: np.ndarray, z0: float, z1: float, color: Color, bevel: float = 0.0) -> mf.Manifold:
    """Extrusion of a CONVEX polygon (N, 2) in x, y from ``z0`` to ``z1`` with edges chamfered by
    ``bevel`` (metres; the hull of an inset full-height and a full-size inset-height extrusion)."""
    cs = mf.CrossSection([np.asarray(poly_xy, float)])
    h = z1 - z0
    if bevel <= 0:
        m = mf.Manifold.extrude(cs, h)
    else:
        inner = mf.Manifold.extrude(cs.offset(-bevel, mf.JoinType.Miter), h)
        outer = mf.Manifold.extrude(cs, h - 2 * bevel).translate([0, 0, bevel])
        m = mf.Manifold.batch_hull([inner, outer])
    return paint(m.translate([0, 0, z0]), color)


def profile_xz(poly_xz: np.ndarray, y0: float, y1: float, color: Color, bevel: float = 0.0) -> mf.Manifold:
    """A convex side profile (N, 2) in x, z extruded across y from ``y0`` to ``y1`` (bevelled)."""
    m = prism(poly_xz, 0.0, y1 - y0, color, bevel)  # built in (x, y=z_profile, z=extrusion)
    # (x, y, z) -> (x, -z, y): rotation about x by +90 degrees; then shift the extrusion to y0..y1
    R = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, y1], [0, 1.0, 0, 0]])
    return m.transform(R)


def annulus_xy(center: Sequence[float], r_out: Sequence[float], r_in: Sequence[float], z0: float, z1: float,
               color: Color, seg: int = 40) -> mf.Manifold:
    """An elliptical ring in the x, y plane from ``z0`` to ``z1``: outer and inner semi-axes (x, y)."""
    t = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    outer = np.column_stack([r_out[0] * np.cos(t), r_out[1] * np.sin(t)]) + center
    inner = np.column_stack([r_in[0] * np.cos(t), r_in[1] * np.sin(t)])[::-1] + center
    cs = mf.CrossSection([outer, inner])
    return paint(mf.Manifold.extrude(cs, z1 - z0).translate([0, 0, z0]), color)


def union(parts: Sequence[mf.Manifold]) -> mf.Manifold:
    return mf.Manifold.batch_boolean(list(parts), mf.OpType.Add)


def rounded_rect(sx: float, sy: float, r: float, n: int = 6, center: Sequence[float] = (0, 0)) -> np.ndarray:
    """(N, 2) convex rounded rectangle outline, counter-clockwise."""
    pts = []
    for cx, cy, a0 in ((1, 1, 0), (-1, 1, 90), (-1, -1, 180), (1, -1, 270)):
        for a in np.radians(np.linspace(a0, a0 + 90, n)):
            pts.append([cx * (sx / 2 - r) + r * np.cos(a), cy * (sy / 2 - r) + r * np.sin(a)])
    return np.asarray(pts) + center


# ---------------------------------------------------------------------------------- to trimesh

def to_trimesh(m: mf.Manifold, smooth_deg: float = SMOOTH_DEG) -> trimesh.Trimesh:
    """Triangle mesh with vertex colours; vertices split at colour seams and at edges sharper than
    ``smooth_deg`` (so shading keeps crisp edges and smooth bevels)."""
    mesh = m.to_mesh()
    props = np.asarray(mesh.vert_properties, dtype=np.float64)
    tris = np.asarray(mesh.tri_verts, dtype=np.int64)
    pos = props[:, :3]
    col = np.clip(np.rint(props[:, 3:6] * 255), 0, 255).astype(np.uint8)
    # Merge by position only for topology (manifold splits vertices at property seams).
    _, pid = np.unique(np.round(pos, 9), axis=0, return_inverse=True)
    pid = pid.reshape(-1)
    ptri = pid[tris]
    geo = trimesh.Trimesh(pos[np.unique(pid, return_index=True)[1]], ptri, process=False)
    normals = geo.face_normals
    nf = len(tris)
    corner = np.arange(nf * 3).reshape(nf, 3)  # corner id = 3 f + k
    # Join corners across an edge when the faces are smooth enough and the colours agree.
    adj = geo.face_adjacency
    adj_edges = geo.face_adjacency_edges
    cosang = np.einsum("ij,ij->i", normals[adj[:, 0]], normals[adj[:, 1]])
    smooth = cosang > np.cos(np.radians(smooth_deg))
    rows, cols = [], []
    for (fa, fb), edge, ok in zip(adj, adj_edges, smooth, strict=True):
        if not ok:
            continue
        for v in edge:
            ka = int(np.nonzero(ptri[fa] == v)[0][0])
            kb = int(np.nonzero(ptri[fb] == v)[0][0])
            if (col[tris[fa, ka]] == col[tris[fb, kb]]).all():
                rows.append(corner[fa, ka])
                cols.append(corner[fb, kb])
    g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(nf * 3, nf * 3))
    _, label = connected_components(g, directed=False)
    # Corners of one vertex position with the same label become one output vertex.
    key = np.stack([pid[tris].reshape(-1), label], axis=1)
    uniq, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    corner_src = tris.reshape(-1)
    verts = pos[corner_src[first]]
    colors = np.concatenate([col[corner_src[first]], np.full((len(uniq), 1), 255, np.uint8)], axis=1)
    out = trimesh.Trimesh(verts, inv.reshape(nf, 3), process=False)
    out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=colors)
    return out


def mottle(mesh: trimesh.Trimesh, rng: np.random.Generator, amount: float = 0.05) -> trimesh.Trimesh:
    """Vertex colours varied by a smooth random field of relative amplitude ``amount`` (scan-like
    albedo unevenness); positions unchanged."""
    v = mesh.vertices
    k = rng.normal(0, 1, (4, 3)) * 60.0  # spatial frequencies, 1/metres
    ph = rng.uniform(0, 2 * np.pi, 4)
    field_ = np.sin(v @ k.T + ph).mean(axis=1)
    c = mesh.visual.vertex_colors.astype(np.float64)
    c[:, :3] *= (1.0 + amount * field_)[:, None]
    out = mesh.copy()
    out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=np.clip(np.rint(c), 0, 255).astype(np.uint8))
    return out


def _unit(v: Sequence[float]) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


# ----------------------------------------------------------------------------------------- box

def box_model(model_id: str, L: float, W: float, H: float, *, wall: float = 0.006, lid_t: float = 0.008,
              r: float = 0.004, upper_deg: float = 110.0, base_c: Color = (176, 122, 74),
              lid_c: Color = (196, 146, 96), inside_c: Color = (120, 84, 52),
              metal_c: Color = (150, 150, 155),
              band_c: Color | None = None, latch: bool = False, description: str = "") -> ModelSpec:
    """A box (length L along x, width W along y, height H; metres) with a lid hinged on its back
    top edge. The hinge axis runs along y behind the back wall, just above the walls' top; the lid
    opens by a positive angle about -y up to ``upper_deg``."""
    rk, rp = 0.0035, 0.0012                    # hinge knuckle and pin radii
    xa, za = -L / 2 - rk - 0.0015, H + GAP     # hinge axis (x, z): behind the back wall, at the rim
    base = [box([-L / 2, -W / 2, 0], [L / 2, W / 2, H], base_c, r)]
    if band_c is not None:  # a printed band around the walls
        e = 0.0004
        base.append(box([-L / 2 - e, -W / 2 - e, 0.35 * H], [L / 2 + e, W / 2 + e, 0.55 * H], band_c))
    # Two hinges: a lid knuckle (bored for the pin) between two base knuckles on leaves screwed to
    # the back wall; the base's pin runs through all three, 0.3 mm clear of the lid's bore.
    lid_k, base_k = [], []
    for yc in (-W / 2 + 0.025, W / 2 - 0.025):
        lid_k.append((yc - 0.008, yc + 0.008))
        base_k += [(yc - 0.008 - GAP - 0.007, yc - 0.008 - GAP), (yc + 0.008 + GAP, yc + 0.008 + GAP + 0.007)]
    for y0, y1 in base_k:
        base.append(cylinder(rk, [xa, y0, za], [xa, y1, za], metal_c, 16))
        base.append(box([xa, y0, za - rk - 0.012], [-L / 2 + 0.0005, y1, za - 0.3 * rk], metal_c))
    for (y0, _), (_, y1) in zip(base_k[::2], base_k[1::2], strict=True):
        base.append(cylinder(rp, [xa, y0, za], [xa, y1, za], metal_c, 12))
    if latch:
        base.append(box([L / 2 - 0.0005, -0.012, H - 0.014], [L / 2 + 0.004, 0.012, H - 0.004], metal_c,
                        0.001))
    cavity = box([-L / 2 + wall, -W / 2 + wall, wall], [L / 2 - wall, W / 2 - wall, H + 0.01], inside_c,
                 max(r - wall, 0.001))
    base_m = union(base) - cavity
    tab_t = 0.003
    lid = [box([xa, -W / 2, za], [L / 2 + GAP + tab_t, W / 2, za + lid_t], lid_c, min(r, lid_t / 2.5))]
    if not latch:  # a front pull tab (a latched box has the latch there instead)
        lid.append(box([L / 2 + GAP, -0.018, H - 0.012], [L / 2 + GAP + tab_t, 0.018, za + lid_t * 0.6],
                       lid_c, 0.001))
    for y0, y1 in lid_k:
        lid.append(cylinder(rk, [xa, y0, za], [xa, y1, za], metal_c, 16))
    lid_m = union(lid)
    for y0, y1 in base_k:  # notches in the lid's back edge around the base knuckles
        lid_m = lid_m - box([xa - rk - 0.002, y0 - GAP, za - rk - 0.002], [xa + rk + GAP, y1 + GAP, za + lid_t + 0.002],
                            lid_c)
    for y0, y1 in lid_k:  # the bores
        lid_m = lid_m - cylinder(rp + 0.0003, [xa, y0 - 0.001, za], [xa, y1 + 0.001, za], metal_c, 12)
    joint = JointSpec("lid_hinge", "revolute", "base_link", "link1", np.array([xa, 0.0, za]),
                      np.array([0.0, -1.0, 0.0]), 0.0, float(np.radians(upper_deg)))
    return ModelSpec(model_id, "box", description or f"box {L * 100:.0f} x {W * 100:.0f} x {H * 100:.0f} cm",
                     {"base_link": to_trimesh(base_m), "link1": to_trimesh(lid_m)}, [joint],
                     {"L": L, "W": W, "H": H, "wall": wall, "lid_t": lid_t, "hinge_x": xa, "knuckle_r": rk,
                      "tab": not latch})


# ------------------------------------------------------------------------------------- stapler

def stapler_model(model_id: str, L: float, *, wb: float = 0.038, wa: float = 0.028, tb: float = 0.008,
                  arm_h: float = 0.030, upper_deg: float = 75.0, base_c: Color = (30, 30, 32),
                  arm_c: Color = (25, 25, 28), metal_c: Color = (175, 178, 182),
                  accent_c: Color = (190, 30, 35),
                  description: str = "") -> ModelSpec:
    """A desk stapler ``L`` long (metres): a base plate with an anvil and a hinge bracket at the
    back, and the arm (magazine + cover) hinged on the bracket. The arm opens by a positive angle
    about -y (its nose goes up)."""
    x0, x1 = -L / 2, L / 2
    rc = 0.007                                      # radius of the arm's back end around the axis
    z_bot = tb + 0.0008 + 0.003                     # arm underside: above the anvil by 3 mm
    xa, za = x0 + 0.016, z_bot + rc                 # hinge axis
    ch_t = 0.003                                    # bracket cheek thickness
    yc = wa / 2 + GAP                               # cheeks' inner faces
    base = [prism(rounded_rect(L, wb, min(0.012, wb / 2.5)), 0.0, tb, base_c, 0.0015)]
    base.append(box([x1 - 0.05, -0.009, tb - 0.0003], [x1 - 0.012, 0.009, tb + 0.0008], metal_c, 0.0003))
    for s in (-1, 1):
        ylo, yhi = (yc, yc + ch_t) if s > 0 else (-yc - ch_t, -yc)
        cheek = np.array([[xa - rc, tb - 0.001], [xa + rc + 0.012, tb - 0.001],
                          [xa + rc * 0.9, za + rc * 0.6], [xa, za + rc * 0.9],
                          [xa - rc * 0.9, za + rc * 0.6]])
        base.append(profile_xz(cheek, ylo, yhi, metal_c, 0.0006))
        yr = yhi if s > 0 else ylo
        base.append(cylinder(0.0028, [xa, yr - s * 0.0002, za], [xa, yr + s * 0.0012, za], metal_c, 16))
    base.append(cylinder(0.002, [xa, -yc - ch_t, za], [xa, yc + ch_t, za], metal_c, 16))  # the hinge pin
    base_m = union(base)
    # Arm side profile (x, z): a rising then falling top over a flat underside, its back end the
    # circle of radius rc around the axis (so the arm turns in place at the bracket).
    xs = np.linspace(xa, x1 - 0.004, 12)
    t = (xs - xa) / (x1 - 0.004 - xa)
    hump = np.sin(np.pi * np.clip(0.15 + 0.85 * t, 0, 1)) ** 0.6 * (1 - 0.35 * t)
    top = z_bot + 2 * rc + (arm_h - 2 * rc) * hump
    top[-1] = min(top[-1], z_bot + 0.012)
    ang = np.radians(np.linspace(90, 270, 9))
    back = np.column_stack([xa + rc * np.cos(ang), za + rc * np.sin(ang)])
    poly = np.concatenate([back, [[x1 - 0.004, z_bot]], np.column_stack([xs, top])[::-1][:-1]])
    from scipy.spatial import ConvexHull
    poly = poly[ConvexHull(poly).vertices]
    arm = [profile_xz(poly, -wa / 2, wa / 2, arm_c, 0.002)]
    # metal magazine rail under the arm and a coloured cap on top
    arm.append(box([xa + rc, -wa / 2 + 0.003, z_bot], [x1 - 0.012, wa / 2 - 0.003, z_bot + 0.004], metal_c,
                   0.0005))
    cap = poly.copy()
    cap[:, 1] += 0.0012
    arm.append(profile_xz(cap, -wa / 2 + 0.004, wa / 2 - 0.004, accent_c, 0.0015)
               - box([x0 - 0.1, -wa, -0.1], [x1 + 0.1, wa, z_bot + arm_h * 0.55], accent_c))
    arm_m = union(arm) - cylinder(0.0023, [xa, -wa, za], [xa, wa, za], metal_c, 16)  # bore for the pin
    joint = JointSpec("arm_hinge", "revolute", "base_link", "link1", np.array([xa, 0.0, za]),
                      np.array([0.0, -1.0, 0.0]), 0.0, float(np.radians(upper_deg)))
    return ModelSpec(model_id, "stapler", description or f"stapler {L * 100:.1f} cm",
                     {"base_link": to_trimesh(base_m), "link1": to_trimesh(arm_m)}, [joint], {"L": L})


# -------------------------------------------------------------------------------------- cutter

def cutter_model(model_id: str, L: float, *, W: float = 0.020, H: float = 0.014, blade_h: float = 0.009,
                 travel: float = 0.05, body_c: Color = (235, 190, 30), grip_c: Color = (35, 35, 38),
                 metal_c: Color = (170, 172, 178), knob_c: Color = (35, 35, 38),
                 description: str = "") -> ModelSpec:
    """A snap-off blade cutter ``L`` long (metres): a hollow handle with a channel open at the
    front and a slot on top, and the blade carrier that slides in it (blade, carrier, stem and
    thumb knob) along +x by up to ``travel``."""
    x0, x1 = -L / 2, L / 2
    zc = H / 2                                     # channel centre height
    wc, hc = 0.0045, blade_h + 0.003               # channel width (y) and height (z)
    ws = 0.0035                                    # top slot width
    slot0, slot1 = x0 + 0.03, x0 + 0.03 + travel + 0.016
    nose = 0.022
    handle = [box([x0, -W / 2, 0], [x1 - nose, W / 2, H], body_c, 0.004),
              box([x1 - nose - 0.002, -W / 2 + 0.0008, 0.0008], [x1, W / 2 - 0.0008, H - 0.0008], metal_c,
                  0.002)]
    for s in (-1, 1):  # rubber grip pads on both sides
        y = s * W / 2
        handle.append(box([x0 + 0.012, min(y, y + s * 0.0008) - 0.0006, 0.0025],
                          [x0 + 0.012 + 0.45 * L, max(y, y + s * 0.0008) + 0.0006, H - 0.0025], grip_c,
                          0.001))
    channel = box([x0 + 0.008, -wc / 2, zc - hc / 2], [x1 + 0.01, wc / 2, zc + hc / 2], (60, 60, 60))
    slot = box([slot0, -ws / 2, zc], [slot1, ws / 2, H + 0.01], (60, 60, 60))
    handle_m = union(handle) - channel - slot
    # Carrier in the channel, stem through the slot, knob over the top; blade ahead of the carrier.
    g = 0.0005
    c0, c1 = slot0 + 0.002, slot0 + 0.014          # stem / knob x span at rest
    parts = [box([c0 - 0.02, -wc / 2 + g, zc - hc / 2 + g], [c1 + 0.004, wc / 2 - g, zc + hc / 2 - g],
                 (80, 80, 84)),
             box([c0, -ws / 2 + g, zc], [c1, ws / 2 - g, H + GAP + 0.0005], knob_c),
             box([c0 - 0.003, -0.0055, H + GAP], [c1 + 0.003, 0.0055, H + GAP + 0.005], knob_c, 0.002)]
    for k in range(4):  # ridges on the knob
        xk = c0 + (k + 0.5) * (c1 - c0) / 4
        zk = H + GAP + 0.005
        parts.append(cylinder(0.0009, [xk, -0.005, zk], [xk, 0.005, zk], knob_c, 10))
    tip = x1 - 0.002                                # blade tip at rest: just inside the nose
    bz0, bz1 = zc - blade_h / 2, zc + blade_h / 2
    blade = np.array([[c1, bz0], [tip - 0.006, bz0], [tip, bz0 + 0.2 * blade_h], [tip - blade_h * 0.6, bz1],
                      [c1, bz1]])
    parts.append(profile_xz(blade, -0.00025, 0.00025, metal_c))
    blade_m = union(parts)
    upper = slot1 - c1 - g
    joint = JointSpec("blade_slide", "prismatic", "base_link", "link1", np.array([x0, 0.0, zc]),
                      np.array([1.0, 0.0, 0.0]), 0.0, float(upper))
    return ModelSpec(model_id, "cutter", description or f"cutter {L * 100:.1f} cm",
                     {"base_link": to_trimesh(handle_m), "link1": to_trimesh(blade_m)}, [joint],
                     {"L": L, "travel": upper})


# -------------------------------------------------------------------------------------- drawer

def drawer_model(model_id: str, D: float, W: float, H: float, n: int, *, t: float = 0.008,
                 body_c: Color = (215, 205, 188), front_c: Color = (190, 140, 90),
                 inside_c: Color = (150, 140, 125), knob_c: Color = (60, 60, 64), knob: str = "round",
                 pull: float = 0.7, description: str = "") -> ModelSpec:
    """A cabinet ``D`` deep (x), ``W`` wide (y), ``H`` tall (metres) with ``n`` drawers stacked in
    compartments open at the front; each drawer slides out along +x by up to ``pull`` of its depth."""
    r = 0.004
    cab = [box([-D / 2, -W / 2, 0], [D / 2, W / 2, H], body_c, r)]
    for sx in (-1, 1):  # feet
        for sy in (-1, 1):
            cab.append(cylinder(0.008, [sx * (D / 2 - 0.02), sy * (W / 2 - 0.02), 0.0],
                                [sx * (D / 2 - 0.02), sy * (W / 2 - 0.02), 0.005], (50, 50, 50), 16))
    foot = 0.004                                   # feet overlap the body by 1 mm (one solid)
    cab = [c.translate([0, 0, foot]) if i == 0 else c for i, c in enumerate(cab)]
    h_in = (H - t * (n + 1)) / n
    back = D / 2 - 0.006                           # compartments stop 6 mm before the back
    comps, drawers, joints = [], {}, []
    cab_m = union(cab)
    for i in range(n):
        z0 = foot + t + i * (h_in + t)
        comps.append(box([-back, -W / 2 + t, z0], [D / 2 + 0.01, W / 2 - t, z0 + h_in], inside_c))
        # drawer: tray + front panel + knob, GAP inside the compartment, front 0.5 mm behind the face
        fx1 = D / 2 - 0.0005
        fx0 = fx1 - 0.010
        y0, y1 = -W / 2 + t + GAP, W / 2 - t - GAP
        dz0, dz1 = z0 + GAP, z0 + h_in - GAP
        tray = box([-back + GAP, y0, dz0], [fx0 + 0.001, y1, dz1 - 0.004], front_c, 0.001)
        tray = tray - box([-back + GAP + 0.004, y0 + 0.004, dz0 + 0.004], [fx0, y1 - 0.004, dz1 + 0.01],
                          inside_c)
        front = box([fx0, y0, dz0], [fx1, y1, dz1], front_c, 0.002)
        zk = (dz0 + dz1) / 2
        if knob == "round":
            k = union([cylinder(0.004, [fx1 - 0.001, 0, zk], [fx1 + 0.010, 0, zk], knob_c, 16),
                       cylinder(0.009, [fx1 + 0.010, 0, zk], [fx1 + 0.016, 0, zk], knob_c, 24)])
        else:  # a bar pull
            k = union([cylinder(0.003, [fx1 - 0.001, sy * 0.03, zk], [fx1 + 0.012, sy * 0.03, zk], knob_c, 12)
                       for sy in (-1, 1)]
                      + [box([fx1 + 0.009, -0.038, zk - 0.004], [fx1 + 0.015, 0.038, zk + 0.004], knob_c,
                             0.0025)])
        name = f"link{i + 1}"
        drawers[name] = to_trimesh(union([tray, front, k]))
        joints.append(JointSpec(f"drawer{i + 1}_slide", "prismatic", "base_link", name,
                                np.array([D / 2, 0.0, zk]), np.array([1.0, 0.0, 0.0]), 0.0,
                                float(pull * (fx1 - (-back + GAP)))))
    cab_m = cab_m - union(comps)
    parts = {"base_link": to_trimesh(cab_m), **drawers}
    return ModelSpec(model_id, "drawer", description or f"{n}-drawer cabinet {W * 100:.0f} cm", parts, joints,
                     {"D": D, "W": W, "H": H, "n": n})


# ------------------------------------------------------------------------------------ scissors

def scissors_model(model_id: str, L: float, *, blade_frac: float = 0.55, bw: float = 0.016,
                   tm: float = 0.0018, th: float = 0.006, ring: tuple[float, float] = (0.018, 0.012),
                   ring2: tuple[float, float] | None = None,
                   upper_deg: float = 60.0, blunt: bool = False, metal_c: Color = (185, 188, 194),
                   handle_c: Color = (20, 20, 22), description: str = "") -> ModelSpec:
    """Scissors ``L`` long (metres): two halves on one pivot pin, neither a base. Each half is a
    blade (ahead of the pivot, along +x) and a handle ring (behind it); the halves lie in two layers
    (``tm`` metal thick, ``GAP`` apart), the handles thicker (``th``) away from the other layer.
    The pivot is the model origin; link2 opens by a positive angle about +z."""
    Lb = blade_frac * L
    xr = L - Lb                                    # ring centre distance behind the pivot (+ ring size)
    rp = 0.006
    ring2 = ring2 or ring

    def half(sign: float, z0: float, zm1: float, zh0: float, zh1: float, ring_r) -> mf.Manifold:
        # blade leaf: symmetric about y = 0, tapering to the tip
        xs = np.linspace(0, Lb, 10)
        w = bw / 2 * (1 - (xs / Lb) ** 1.6) + (0.0015 if blunt else 0.0003)
        ang = np.radians(np.linspace(90, 270, 7))
        back_arc = np.column_stack([rp * 1.2 * np.cos(ang), rp * 1.2 * np.sin(ang)])
        leaf = np.concatenate([np.column_stack([xs, -w]), np.column_stack([xs, w])[::-1], back_arc])
        from scipy.spatial import ConvexHull
        leaf = leaf[ConvexHull(leaf).vertices]
        metal = prism(leaf, z0, zm1, metal_c, 0.0003)
        rx, ry = ring_r
        cx, cy = -(xr - rx * 0.9), sign * (ry + 0.0015)
        shank = np.array([[-rp * 0.6, -0.004], [-rp * 0.6, 0.004], [cx + rx * 0.5, cy + 0.005 * sign],
                          [cx + rx * 0.5, cy - 0.005 * sign]])
        shank = shank[ConvexHull(shank).vertices]
        handle = union([prism(shank, zh0, zh1, handle_c, 0.0008),
                        annulus_xy([cx, cy], [rx, ry], [rx - 0.0045, ry - 0.0045], zh0, zh1, handle_c)])
        return union([metal, handle])

    g = GAP
    a = half(+1, 0.0, tm, -(th - tm), tm, ring)
    b = half(-1, tm + g, 2 * tm + g, tm + g, tm + g + th, ring2)
    top = 2 * tm + g + 0.0012
    a = union([a, cylinder(0.003, [0, 0, -0.0009], [0, 0, 0.0001], metal_c, 16),          # nut
               cylinder(0.0015, [0, 0, -0.0005], [0, 0, top], metal_c, 12)])               # the pivot pin
    b = union([b, cylinder(0.0035, [0, 0, 2 * tm + g - 0.0001], [0, 0, top], metal_c, 16)])  # screw head
    b = b - cylinder(0.0018, [0, 0, -0.01], [0, 0, top + 0.01], metal_c, 12)                # its bore
    joint = JointSpec("pivot", "revolute", "link1", "link2", np.array([0.0, 0.0, tm + g / 2]),
                      np.array([0.0, 0.0, 1.0]), 0.0, float(np.radians(upper_deg)))
    return ModelSpec(model_id, "scissors", description or f"scissors {L * 100:.0f} cm",
                     {"link1": to_trimesh(a), "link2": to_trimesh(b)}, [joint], {"L": L, "layer_z": tm + g / 2})


# ------------------------------------------------------------------------------------- catalogue

def catalogue() -> list[ModelSpec]:
    """Every bundled model, in a fixed order (deterministic: no randomness in the shapes)."""
    return [
        box_model("box_01", 0.20, 0.14, 0.08, description="cardboard box with a hinged lid, 20 cm",
                  band_c=(120, 160, 200)),
        box_model("box_02", 0.12, 0.12, 0.06, wall=0.005, lid_t=0.010, r=0.005, upper_deg=100,
                  base_c=(40, 60, 120), lid_c=(50, 72, 140), inside_c=(170, 40, 50), metal_c=(200, 170, 90),
                  description="square jewellery box, 12 cm"),
        box_model("box_03", 0.24, 0.16, 0.10, wall=0.006, lid_t=0.008, r=0.004, upper_deg=115,
                  base_c=(70, 120, 80), lid_c=(210, 215, 210), inside_c=(60, 100, 68),
                  description="plastic storage box, 24 cm"),
        stapler_model("stapler_01", 0.155, description="classic desk stapler, black with red cap, 15.5 cm"),
        stapler_model("stapler_02", 0.125, wb=0.032, wa=0.024, arm_h=0.025, upper_deg=65,
                      base_c=(180, 30, 35), arm_c=(200, 35, 40), accent_c=(230, 230, 232),
                      description="mini stapler, red, 12.5 cm"),
        stapler_model("stapler_03", 0.175, wb=0.045, wa=0.032, tb=0.010, arm_h=0.036, upper_deg=85,
                      base_c=(60, 64, 70), arm_c=(40, 80, 150), accent_c=(180, 184, 190),
                      description="heavy desk stapler, blue and grey, 17.5 cm"),
        cutter_model("cutter_01", 0.150, description="snap-off cutter, yellow, 15 cm"),
        cutter_model("cutter_02", 0.130, W=0.015, H=0.011, blade_h=0.0075, travel=0.04, body_c=(30, 90, 170),
                     grip_c=(20, 40, 80), knob_c=(230, 230, 235), description="slim cutter, blue, 13 cm"),
        cutter_model("cutter_03", 0.170, W=0.024, H=0.017, blade_h=0.011, travel=0.06, body_c=(240, 120, 20),
                     grip_c=(40, 40, 40), description="heavy-duty cutter, orange, 17 cm"),
        drawer_model("drawer_01", 0.20, 0.22, 0.11, 1, description="one-drawer desk organiser, 22 cm"),
        drawer_model("drawer_02", 0.22, 0.20, 0.26, 3, body_c=(240, 240, 238), front_c=(90, 150, 200),
                     inside_c=(200, 200, 198), knob_c=(240, 240, 238),
                     description="three-drawer tower, white, 26 cm"),
        drawer_model("drawer_03", 0.24, 0.30, 0.21, 3, body_c=(90, 94, 100), front_c=(150, 155, 162),
                     inside_c=(70, 72, 76), knob_c=(30, 30, 32), knob="bar",
                     description="three-drawer cabinet, grey metal, 30 cm"),
        scissors_model("scissors_01", 0.17, description="office scissors, black handles, 17 cm"),
        scissors_model("scissors_02", 0.13, bw=0.013, ring=(0.015, 0.011), upper_deg=55, blunt=True,
                       handle_c=(40, 160, 70), description="children's scissors, green, rounded tips, 13 cm"),
        scissors_model("scissors_03", 0.20, bw=0.019, ring=(0.022, 0.013), ring2=(0.028, 0.016), upper_deg=65,
                       handle_c=(235, 110, 30),
                       description="large scissors, orange asymmetric handles, 20 cm"),
    ]


# -------------------------------------------------------------------------- training variants

VARIANT_CATEGORIES = ("box", "stapler", "cutter", "drawer", "scissors")


def _color(rng: np.random.Generator, lo: int = 20, hi: int = 240) -> Color:
    return tuple(int(v) for v in rng.integers(lo, hi + 1, 3))


def variant_spec(category: str, model_id: str, rng: np.random.Generator) -> ModelSpec:
    """One procedural model of ``category`` with its parameters drawn by ``rng`` in ranges around
    the catalogue's two seen models of the category (the length: their span widened by a quarter on
    each side, which keeps every unseen ``*_03`` length out, tests/test_variants.py; ratios to the
    length where the seen models keep them), colours drawn at random. Lengths in metres."""
    u = rng.uniform
    if category == "box":
        L = u(0.10, 0.22)  # seen 12 and 20 cm
        band = _color(rng) if rng.random() < 0.4 else None
        return box_model(model_id, L, L * u(0.65, 1.0), L * u(0.35, 0.55), wall=u(0.0045, 0.0065),
                         lid_t=u(0.007, 0.011), r=u(0.003, 0.0055), upper_deg=u(95, 115), base_c=_color(rng),
                         lid_c=_color(rng), inside_c=_color(rng), metal_c=_color(rng, 120, 220), band_c=band,
                         latch=bool(rng.random() < 0.3), description=f"box variant, {L * 100:.0f} cm")
    if category == "stapler":
        L = u(0.1175, 0.1625)  # seen 12.5 and 15.5 cm
        return stapler_model(model_id, L, wb=L * u(0.235, 0.265), wa=L * u(0.17, 0.2), tb=u(0.007, 0.009),
                             arm_h=L * u(0.18, 0.21), upper_deg=u(60, 80), base_c=_color(rng), arm_c=_color(rng),
                             metal_c=_color(rng, 140, 220), accent_c=_color(rng),
                             description=f"stapler variant, {L * 100:.1f} cm")
    if category == "cutter":
        s = u(0.125 / 0.15, 0.155 / 0.15)  # relative to cutter_01 (15 cm); seen 13 and 15 cm
        L = 0.15 * s
        return cutter_model(model_id, L, W=0.020 * s * u(0.88, 1.05), H=0.014 * s, blade_h=0.009 * s,
                            travel=0.05 * s * u(0.85, 1.0), body_c=_color(rng), grip_c=_color(rng, 10, 120),
                            metal_c=_color(rng, 140, 220), knob_c=_color(rng),
                            description=f"cutter variant, {L * 100:.1f} cm")
    if category == "drawer":
        n = int(rng.choice([1, 3]))  # FAOM's drawer template: 1 or 3 drawers
        t = 0.008
        H = n * u(0.065, 0.095) + t * (n + 1)
        W = u(0.18, 0.26)
        return drawer_model(model_id, u(0.18, 0.24), W, H, n, t=t, body_c=_color(rng), front_c=_color(rng),
                            inside_c=_color(rng), knob_c=_color(rng), knob="bar" if rng.random() < 0.4 else "round",
                            pull=u(0.6, 0.75), description=f"{n}-drawer cabinet variant, {W * 100:.0f} cm")
    if category == "scissors":
        L = u(0.12, 0.18)  # seen 13 and 17 cm
        rx = L * u(0.1, 0.115)
        ring = (rx, rx * u(0.67, 0.75))
        ring2 = (ring[0] * u(1.0, 1.2), ring[1] * u(1.0, 1.2)) if rng.random() < 0.5 else None
        return scissors_model(model_id, L, blade_frac=u(0.5, 0.6), bw=L * u(0.09, 0.1), ring=ring, ring2=ring2,
                              upper_deg=u(50, 65), blunt=bool(rng.random() < 0.3), metal_c=_color(rng, 140, 220),
                              handle_c=_color(rng), description=f"scissors variant, {L * 100:.0f} cm")
    raise ValueError(f"no variants for category {category!r} (known: {', '.join(VARIANT_CATEGORIES)})")


def variants(category: str, n: int, seed: int) -> list[ModelSpec]:
    """``n`` training-only models of ``category`` (``variant_spec``), ids ``<category>_v<seed>_<k>``
    (k = 01 ..), never a catalogue id; the same (category, n, seed) gives the same models, and the
    first ``m`` of ``n`` are those of ``m``."""
    if category not in VARIANT_CATEGORIES:
        raise ValueError(f"no variants for category {category!r} (known: {', '.join(VARIANT_CATEGORIES)})")
    c = VARIANT_CATEGORIES.index(category)
    return [variant_spec(category, f"{category}_v{seed}_{k + 1:02d}", np.random.default_rng([seed, c, k]))
            for k in range(n)]
