"""Video verification: render each joint sweeping its range (headless, through reart_data.render).

Per movable joint ``J`` this writes ``renders/J.gif`` (or ``.mp4``), the sweep rest -> upper ->
lower -> rest, and ``renders/J_sheet.png``, a contact sheet of evenly spaced states with the
state printed on each frame. The camera looks at the swept volume from the template's ``iso``
direction (front-left-above, canonical frame); the joint axis is drawn in red, the moving parts
keep their texture (or colour) and every part gets a thin outline from the part-id map so part
boundaries are visible. All files are written atomically.
"""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np
import trimesh

from reart_data.camera import Intrinsics
from reart_data.errors import InputError
from reart_data.io import atomic_write_bytes
from reart_data.model import ArticulatedModel
from reart_data.transforms import apply, invert, look_at

from .sweep import motion, subtree

log = logging.getLogger(__name__)


def sweep_states(jtype: str, lower: float, upper: float, n: int) -> np.ndarray:
    """``n`` states: rest -> upper -> lower -> rest (continuous: one turn)."""
    if jtype == "continuous":
        return np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    q0 = float(np.clip(0.0, lower, upper))
    legs = [(q0, upper), (upper, lower), (lower, q0)]
    lengths = np.array([abs(b - a) for a, b in legs])
    if lengths.sum() <= 0:
        return np.full(n, q0)
    share = n * lengths / lengths.sum()
    counts = np.floor(share).astype(int)
    for i in np.argsort(-(share - counts))[: n - counts.sum()]:  # largest remainders get the rest
        counts[i] += 1
    out = [np.linspace(a, b, c, endpoint=False) for (a, b), c in zip(legs, counts, strict=True) if c > 0]
    return np.concatenate(out)


def camera_for(bounds: np.ndarray, size: int, direction=(1.0, -1.2, 0.9)) -> tuple[Intrinsics, np.ndarray]:
    """Intrinsics and ``T_cam_canon`` of a 35 deg camera that sees the whole box ``bounds``."""
    center = bounds.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(bounds[1] - bounds[0]))
    fov = np.radians(35.0)
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    dist = radius / np.sin(fov / 2) * 1.02
    T_canon_cam = look_at(center + d * dist, center, (0.0, 0.0, 1.0))
    f = (size / 2) / np.tan(fov / 2)
    return Intrinsics(f, f, (size - 1) / 2, (size - 1) / 2, size, size), invert(T_canon_cam)


class JointAnimator:
    """Renders sweeps of a model's joints; one renderer, GPU meshes cached per part."""

    def __init__(self, model: ArticulatedModel, meshes: dict[str, trimesh.Trimesh], size: int = 384,
                 backend: str | None = None):
        from reart_data.render import Renderer, RenderMesh

        self.model, self.meshes, self.size = model, meshes, size
        self.render_meshes = {n: RenderMesh.from_trimesh(m, name=n) for n, m in meshes.items()}
        self.renderer = Renderer(Intrinsics(500, 500, size / 2, size / 2, size, size), backend=backend)
        self.part_ids = {n: i + 1 for i, n in enumerate(meshes)}

    def close(self) -> None:
        self.renderer.close()

    def frames(self, joint: str, states: np.ndarray, origin=None, axis=None) -> tuple[list[np.ndarray], dict]:
        """RGB frames (H, W, 3) uint8 of ``joint`` at ``states``; also the camera used."""
        from reart_data.render import Light, RenderItem

        j = self.model.joints[joint]
        zero = {n: 0.0 for n in self.model.movable_joints}
        T0 = self.model.link_poses(zero)[j.parent] @ j.T_parent_joint
        origin = T0[:3, 3] if origin is None else np.asarray(origin, float)
        axis = T0[:3, :3] @ j.axis if axis is None else np.asarray(axis, float)
        moving = set(subtree(self.model, j.child))
        # camera: fit the swept volume
        pts = []
        for q in np.linspace(states.min(), states.max(), 9):
            T = motion(j.type, origin, axis, q)
            for n, m in self.meshes.items():
                v = m.bounding_box.vertices
                pts.append(apply(T, v) if n in moving else v)
        pts = np.concatenate(pts)
        bounds = np.stack([pts.min(0), pts.max(0)])
        K, T_cam_canon = camera_for(bounds, self.size)
        self.renderer.set_intrinsics(K)
        lights = (Light((0.3, 0.6, 1.0), (1.0, 1.0, 1.0), 0.75), Light((-0.6, 0.2, 0.5), (1.0, 1.0, 1.0), 0.35))
        frames = []
        for q in states:
            T = motion(j.type, origin, axis, float(q))
            items = [RenderItem(self.render_meshes[n], T_cam_canon @ (T if n in moving else np.eye(4)),
                                instance_id=1, part_id=self.part_ids[n]) for n in self.meshes]
            out = self.renderer.render(items, lights=lights, ambient=(0.35, 0.35, 0.35))
            rgb = out.rgb.copy()
            rgb[~out.mask] = (255, 255, 255)
            _outline(rgb, out.part_id)
            _draw_axis(rgb, K, T_cam_canon, origin, axis, j.type, float(np.linalg.norm(bounds[1] - bounds[0])))
            frames.append(rgb)
        return frames, {"intrinsics": K, "T_cam_canon": T_cam_canon}


def _outline(rgb: np.ndarray, ids: np.ndarray) -> None:
    edge = np.zeros(ids.shape, dtype=bool)
    edge[:-1] |= ids[:-1] != ids[1:]
    edge[:, :-1] |= ids[:, :-1] != ids[:, 1:]
    rgb[edge] = (40, 40, 40)


def _draw_axis(rgb, K: Intrinsics, T_cam_canon, origin, axis, jtype: str, size: float) -> None:
    from PIL import Image, ImageDraw

    a = np.asarray(axis, float) / np.linalg.norm(axis)
    half = 0.35 * size
    ends = apply(T_cam_canon, np.stack([origin - a * half, origin + a * half]))
    if (ends[:, 2] <= 1e-6).any():
        return
    uv = K.project(ends)
    img = Image.fromarray(rgb)
    dr = ImageDraw.Draw(img)
    color = (220, 30, 30) if jtype != "prismatic" else (30, 90, 220)
    dr.line([tuple(uv[0]), tuple(uv[1])], fill=color, width=2)
    dr.ellipse([uv[1][0] - 3, uv[1][1] - 3, uv[1][0] + 3, uv[1][1] + 3], fill=color)
    rgb[...] = np.asarray(img)


def label(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    dr = ImageDraw.Draw(img)
    dr.rectangle([0, 0, 8 + 7 * len(text), 16], fill=(255, 255, 255))
    dr.text((4, 3), text, fill=(0, 0, 0))
    return np.asarray(img)


def contact_sheet(frames: list[np.ndarray], cols: int = 4) -> np.ndarray:
    h, w = frames[0].shape[:2]
    rows = (len(frames) + cols - 1) // cols
    sheet = np.full((rows * h, cols * w, 3), 255, dtype=np.uint8)
    for i, f in enumerate(frames):
        r, c = divmod(i, cols)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = f
    return sheet


def encode_png(img: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return buf.getvalue()


def encode_video(frames: list[np.ndarray], fmt: str, fps: float = 12.0) -> bytes:
    import imageio.v3 as iio

    if fmt == "gif":
        return iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
    if fmt == "mp4":
        try:
            return iio.imwrite("<bytes>", np.stack(frames), extension=".mp4", fps=fps)
        except Exception as err:  # imageio raises plugin-specific errors when ffmpeg is missing
            raise InputError(f"cannot write MP4 ({type(err).__name__}: {err}); install imageio-ffmpeg or use "
                             "--format gif") from None
    raise InputError(f"unknown video format {fmt!r} (gif or mp4)")


def animate(model: ArticulatedModel, meshes: dict[str, trimesh.Trimesh], out_dir: Path,
            joints: list[str] | None = None, n_frames: int = 24, sheet_frames: int = 8, size: int = 384,
            fmt: str = "gif", units: str = "m") -> dict[str, dict[str, Path]]:
    """Render every (or the named) movable joint's sweep; return joint -> {video, sheet} paths."""
    from tqdm import tqdm

    names = joints or list(model.movable_joints)
    for n in names:
        if n not in model.joints or not model.joints[n].movable:
            movable = ", ".join(model.movable_joints) or "none"
            raise InputError(f"no movable joint {n!r} (movable joints: {movable})")
    anim = JointAnimator(model, meshes, size=size)
    written: dict[str, dict[str, Path]] = {}
    try:
        for n in tqdm(names, desc="animate", unit="joint", disable=None):
            j = model.joints[n]
            lo = j.lower if j.lower is not None else 0.0
            hi = j.upper if j.upper is not None else 2 * np.pi
            states = sweep_states(j.type, lo, hi, n_frames)
            frames, _ = anim.frames(n, states)
            unit = "m" if j.type == "prismatic" and units == "m" else ("" if j.type == "prismatic" else "rad")
            frames = [label(f, f"{n} q={q:.3f} {unit}") for f, q in zip(frames, states, strict=True)]
            sheet_states = np.linspace(lo, hi, sheet_frames) if j.type != "continuous" else \
                np.linspace(0, 2 * np.pi, sheet_frames, endpoint=False)
            sheet_imgs, _ = anim.frames(n, sheet_states)
            sheet_imgs = [label(f, f"{n} q={q:.3f} {unit}") for f, q in zip(sheet_imgs, sheet_states, strict=True)]
            video = out_dir / f"{n}.{fmt}"
            sheet = out_dir / f"{n}_sheet.png"
            atomic_write_bytes(video, encode_video(frames, fmt))
            atomic_write_bytes(sheet, encode_png(contact_sheet(sheet_imgs)))
            written[n] = {"video": video, "sheet": sheet}
    finally:
        anim.close()
    return written
