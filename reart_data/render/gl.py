"""Single-pass OpenGL back end: colour, depth, ids and NOCS from one draw into several targets.

One framebuffer with three colour attachments (RGBA8 colour; RGBA32F NOCS + camera z; RG32UI
instance / part ids) and a 32-bit float depth buffer. Depth is the camera-frame z written by the
fragment shader (exact, not read back from the non-linear z-buffer); NOCS is the mesh's affine
``T_nocs_obj`` applied per fragment (exact for planar triangles). No multisampling anywhere, so
ids and NOCS are never blended at edges.

Amodal silhouettes (``silhouettes``, ``render_with_silhouettes``) and shadow maps use programs
that take the position only (coverage: the ids; depth: z), computed with the main vertex shader's
very expression, so they cover the same pixels at the same depths. On llvmpipe the cost is mostly
per rasterised triangle, so passes, not pixels, are what to save (``bench/gl_stages.py``).

Why one module (~700 lines): the shaders, the framebuffer and the mesh buffers share one GL
context's state; splitting them would spread that state over modules.
"""

from __future__ import annotations

import ctypes
import logging

import numpy as np

from ..camera import Intrinsics
from ..errors import RenderSetupError
from ..transforms import T_GL_CV, apply
from . import context  # noqa: F401  (chooses the GL platform before PyOpenGL is imported)
from .scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Light, RenderItem, RenderMesh, RenderOutput, Silhouette

from OpenGL import GL  # noqa: E402  isort: skip
from OpenGL.raw.GL.VERSION.GL_1_0 import glReadPixels as _raw_read_pixels  # noqa: E402  isort: skip

log = logging.getLogger(__name__)

MAX_LIGHTS = 8

_VERTEX = """
#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in vec4 a_color;
uniform mat4 u_T_cam_obj;      // OpenCV camera <- object
uniform mat4 u_proj_cv;        // clip <- OpenCV camera (GL projection @ T_GL_CV)
uniform mat3 u_normal_cam;     // inverse-transpose of the linear part of u_T_cam_obj
uniform mat4 u_T_nocs_obj;     // NOCS <- object (affine)
out vec3 v_pos_cam;
out vec3 v_normal_cam;
out vec2 v_uv;
out vec4 v_color;
out vec3 v_nocs;
void main() {
    vec4 p_cam = u_T_cam_obj * vec4(a_pos, 1.0);
    v_pos_cam = p_cam.xyz;
    v_normal_cam = u_normal_cam * a_normal;
    v_uv = a_uv;
    v_color = a_color;
    v_nocs = (u_T_nocs_obj * vec4(a_pos, 1.0)).xyz;
    gl_Position = u_proj_cv * p_cam;
}
"""

_FRAGMENT = """
#version 330 core
in vec3 v_pos_cam;
in vec3 v_normal_cam;
in vec2 v_uv;
in vec4 v_color;
in vec3 v_nocs;
uniform int u_albedo_mode;     // 0 flat, 1 vertex colours, 2 texture
uniform vec4 u_base_color;
uniform sampler2D u_texture;
uniform int u_num_lights;
uniform vec3 u_light_dir[8];   // direction the light travels, camera frame, unit
uniform vec3 u_light_rgb[8];   // colour * intensity
uniform vec3 u_ambient;
uniform uvec2 u_ids;           // instance id, part id
uniform int u_has_nocs;
layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_geom;   // NOCS xyz, camera z (metres)
layout(location = 2) out uvec2 o_ids;
void main() {
    vec4 albedo = u_base_color;
    if (u_albedo_mode == 1) albedo = v_color;
    else if (u_albedo_mode == 2) albedo = texture(u_texture, v_uv);
    vec3 n = normalize(v_normal_cam);
    if (dot(n, v_pos_cam) > 0.0) n = -n;   // two-sided: face the camera
    vec3 light = u_ambient;
    for (int i = 0; i < u_num_lights; ++i)
        light += u_light_rgb[i] * max(dot(n, -u_light_dir[i]), 0.0);
    o_color = vec4(clamp(albedo.rgb * light, 0.0, 1.0), 1.0);
    float nan = intBitsToFloat(0x7fc00000);
    o_geom = vec4(u_has_nocs == 1 ? v_nocs : vec3(nan), v_pos_cam.z);
    o_ids = u_ids;
}
"""

# Depth only (shadow maps) and coverage (silhouettes): the position exactly as the main vertex
# shader computes it (so the same pixels and depths), and z.
_DEPTH_VERTEX = """
#version 330 core
layout(location = 0) in vec3 a_pos;
uniform mat4 u_T_cam_obj;
uniform mat4 u_proj_cv;
out float v_z;
void main() {
    vec4 p_cam = u_T_cam_obj * vec4(a_pos, 1.0);
    v_z = p_cam.z;
    gl_Position = u_proj_cv * p_cam;
}
"""

_DEPTH_FRAGMENT = """
#version 330 core
in float v_z;
layout(location = 0) out float o_z;
void main() {
    o_z = v_z;
}
"""

_COVERAGE_FRAGMENT = """
#version 330 core
uniform uvec2 u_ids;
layout(location = 2) out uvec2 o_ids;
void main() {
    o_ids = u_ids;
}
"""


def _compile(src: str, kind: int) -> int:
    shader = GL.glCreateShader(kind)
    GL.glShaderSource(shader, src)
    GL.glCompileShader(shader)
    if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
        raise RenderSetupError(f"shader compile failed: {GL.glGetShaderInfoLog(shader).decode()}")
    return shader


def _program(vertex: str = _VERTEX, fragment: str = _FRAGMENT) -> int:
    prog = GL.glCreateProgram()
    for src, kind in ((vertex, GL.GL_VERTEX_SHADER), (fragment, GL.GL_FRAGMENT_SHADER)):
        GL.glAttachShader(prog, _compile(src, kind))
    GL.glLinkProgram(prog)
    if not GL.glGetProgramiv(prog, GL.GL_LINK_STATUS):
        raise RenderSetupError(f"shader link failed: {GL.glGetProgramInfoLog(prog).decode()}")
    return prog


_UNIFORMS = ("u_T_cam_obj", "u_proj_cv", "u_normal_cam", "u_T_nocs_obj", "u_albedo_mode", "u_base_color",
             "u_texture", "u_num_lights", "u_light_dir", "u_light_rgb", "u_ambient", "u_ids", "u_has_nocs")


class _Program:
    """A linked program and its uniforms' locations (-1: not in this program)."""

    def __init__(self, vertex: str = _VERTEX, fragment: str = _FRAGMENT):
        self.id = _program(vertex, fragment)
        self.u = {name: GL.glGetUniformLocation(self.id, name) for name in _UNIFORMS}


def _framebuffer(width: int, height: int, formats: tuple[int, ...] = (GL.GL_RGBA8, GL.GL_RGBA32F, GL.GL_RG32UI)
                 ) -> tuple[int, list[int]]:
    """A framebuffer with colour targets of ``formats`` (default: colour, NOCS + z, ids) and a float
    depth buffer (the last of the renderbuffers returned)."""
    fbo = GL.glGenFramebuffers(1)
    GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
    rbos = [int(r) for r in np.atleast_1d(GL.glGenRenderbuffers(len(formats) + 1))]
    for i, fmt in enumerate(formats):
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rbos[i])
        GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, fmt, width, height)
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0 + i, GL.GL_RENDERBUFFER,
                                     rbos[i])
    GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rbos[-1])
    GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT32F, width, height)
    GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER, rbos[-1])
    status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
    if status != GL.GL_FRAMEBUFFER_COMPLETE:
        raise RenderSetupError(f"framebuffer incomplete (status 0x{status:x})")
    return fbo, rbos


def _intersect(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> tuple[int, int, int, int] | None:
    """The overlap of two pixel boxes ``(x0, y0, x1, y1)`` (None: none)."""
    x0, y0, x1, y1 = max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def _pixel_box(mask: np.ndarray, box: tuple[int, int, int, int]) -> list[int] | None:
    """``[x0, y0, x1, y1]`` of the pixels of ``mask`` (all inside ``box``); None if none."""
    x0, y0, x1, y1 = box
    ys, xs = np.nonzero(mask[y0:y1, x0:x1])
    if len(xs) == 0:
        return None
    return [int(xs.min()) + x0, int(ys.min()) + y0, int(xs.max()) + 1 + x0, int(ys.max()) + 1 + y0]


class _GpuMesh:
    """Buffers of one RenderMesh on the GPU."""

    def __init__(self, mesh: RenderMesh):
        n = len(mesh.vertices)
        uv = mesh.uv if mesh.textured else np.zeros((n, 2), np.float32)
        colors = mesh.colors if mesh.colors is not None else np.full((n, 4), 255, np.uint8)
        attrs = np.empty(n, dtype=[("p", "f4", 3), ("n", "f4", 3), ("uv", "f4", 2), ("c", "u1", 4)])
        attrs["p"], attrs["n"], attrs["uv"], attrs["c"] = mesh.vertices, mesh.normals, uv, colors
        self.vao = GL.glGenVertexArrays(1)
        GL.glBindVertexArray(self.vao)
        self.vbo, self.ibo = GL.glGenBuffers(2)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self.vbo)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, attrs.nbytes, attrs, GL.GL_STATIC_DRAW)
        stride = attrs.dtype.itemsize
        for loc, (name, size, gltype, norm) in enumerate(
            [("p", 3, GL.GL_FLOAT, False), ("n", 3, GL.GL_FLOAT, False),
             ("uv", 2, GL.GL_FLOAT, False), ("c", 4, GL.GL_UNSIGNED_BYTE, True)]
        ):
            GL.glEnableVertexAttribArray(loc)
            offset = attrs.dtype.fields[name][1]
            GL.glVertexAttribPointer(loc, size, gltype, norm, stride, ctypes.c_void_p(offset))
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, self.ibo)
        GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, mesh.faces.nbytes, mesh.faces, GL.GL_STATIC_DRAW)
        GL.glBindVertexArray(0)
        self.count = mesh.faces.size
        self.texture = None
        self.mode = 0
        if mesh.textured:
            self.mode = 2
            tex = np.ascontiguousarray(np.flipud(mesh.texture))  # GL's t = 0 is the image's bottom row
            self.texture = GL.glGenTextures(1)
            GL.glBindTexture(GL.GL_TEXTURE_2D, self.texture)
            GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
            GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGBA8, tex.shape[1], tex.shape[0], 0,
                            GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, tex)
            GL.glGenerateMipmap(GL.GL_TEXTURE_2D)
            GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR_MIPMAP_LINEAR)
            GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, GL.GL_LINEAR)
            GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_S, GL.GL_REPEAT)
            GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_T, GL.GL_REPEAT)
        elif mesh.colors is not None:
            self.mode = 1
        self.base_color = mesh.base_color

    def delete(self) -> None:
        GL.glDeleteVertexArrays(1, [self.vao])
        GL.glDeleteBuffers(2, [self.vbo, self.ibo])
        if self.texture is not None:
            GL.glDeleteTextures([self.texture])


class GLRenderer:
    """The default back end. One OpenGL context per instance (per worker process)."""

    name = "gl"

    def __init__(self, intrinsics: Intrinsics, near: float = 0.01, far: float = 100.0):
        self.intrinsics = intrinsics
        self.near, self.far = near, far
        W, H = intrinsics.width, intrinsics.height
        self._platform = context.create_platform(W, H)
        self._prog = _Program()
        self._depth_prog = _Program(_DEPTH_VERTEX, _DEPTH_FRAGMENT)
        self._coverage_prog = _Program(_DEPTH_VERTEX, _COVERAGE_FRAGMENT)
        self._fbo, self._rbos = _framebuffer(W, H)
        self._proj_cv = (intrinsics.gl_projection(near, far) @ T_GL_CV).astype(np.float32)
        self._meshes: dict[int, tuple[RenderMesh, _GpuMesh]] = {}
        self._view: tuple[int, int, list[int]] | None = None  # (size, fbo, renderbuffers) for view depth
        self._canvas: tuple[tuple[int, int], int, int] | None = None  # (size, fbo, renderbuffer): silhouettes
        renderer = GL.glGetString(GL.GL_RENDERER)
        log.info("gl renderer on %s (%s)", renderer.decode() if renderer else "?", context.PLATFORM)

    def set_intrinsics(self, intrinsics: Intrinsics) -> None:
        """Render with another camera from now on (the framebuffers follow its image size)."""
        if intrinsics == self.intrinsics:
            return
        self._platform.make_current()
        if intrinsics.size != self.intrinsics.size:
            GL.glDeleteFramebuffers(1, [self._fbo])
            GL.glDeleteRenderbuffers(4, self._rbos)
            self._fbo, self._rbos = _framebuffer(intrinsics.width, intrinsics.height)
        self.intrinsics = intrinsics
        self._proj_cv = (intrinsics.gl_projection(self.near, self.far) @ T_GL_CV).astype(np.float32)

    def _gpu(self, mesh: RenderMesh) -> _GpuMesh:
        entry = self._meshes.get(mesh.key)
        if entry is None:
            entry = (mesh, _GpuMesh(mesh))
            self._meshes[mesh.key] = entry
        return entry[1]

    def forget(self, mesh: RenderMesh) -> None:
        """Free the GPU buffers of a mesh (it is uploaded again if drawn later)."""
        entry = self._meshes.pop(mesh.key, None)
        if entry is not None:
            self._platform.make_current()
            entry[1].delete()

    def render(self, items: list[RenderItem], lights: tuple[Light, ...] = DEFAULT_LIGHTS,
               ambient: tuple[float, float, float] = DEFAULT_AMBIENT) -> RenderOutput:
        """Draw ``items`` once; return colour, depth, ids and NOCS."""
        W, H = self.intrinsics.width, self.intrinsics.height
        self._platform.make_current()
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        GL.glViewport(0, 0, W, H)
        GL.glDrawBuffers(3, [GL.GL_COLOR_ATTACHMENT0, GL.GL_COLOR_ATTACHMENT1, GL.GL_COLOR_ATTACHMENT2])
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glDisable(GL.GL_BLEND)
        GL.glDisable(GL.GL_MULTISAMPLE)
        # Only the items' screen box is read back: clear and draw inside it alone (scissor).
        box = self._screen_box(items)
        x0, y0, x1, y1 = box
        if x1 <= x0 or y1 <= y0:
            return self._read(W, H, box)
        GL.glEnable(GL.GL_SCISSOR_TEST)
        GL.glScissor(x0, H - y1, x1 - x0, y1 - y0)
        try:
            GL.glClearBufferfv(GL.GL_COLOR, 0, np.zeros(4, np.float32))
            GL.glClearBufferfv(GL.GL_COLOR, 1, np.array([np.nan, np.nan, np.nan, np.nan], np.float32))
            GL.glClearBufferuiv(GL.GL_COLOR, 2, np.zeros(4, np.uint32))
            GL.glClearBufferfv(GL.GL_DEPTH, 0, np.ones(1, np.float32))
            self._draw(items, self._proj_cv, lights, ambient)
            return self._read(W, H, box)
        finally:
            GL.glDisable(GL.GL_SCISSOR_TEST)

    def render_with_silhouettes(self, items: list[RenderItem], groups: list[list[RenderItem]],
                                lights: tuple[Light, ...] = DEFAULT_LIGHTS,
                                ambient: tuple[float, float, float] = DEFAULT_AMBIENT
                                ) -> tuple[RenderOutput, list[Silhouette]]:
        """:meth:`render` of ``items`` and :meth:`silhouettes` of ``groups`` (each a list of some
        of ``items``, the very objects; others are drawn alone), the same maps and masks bit for
        bit, drawing less: where no other item's screen box reaches, a group's silhouette is the
        render's own pixels of it (nothing else draws there), so a group that is all the items of
        its (instance, part) ids is drawn again (coverage only) just over its box's overlap with
        the other items' boxes. On llvmpipe rasterising costs per triangle, and a small scissor
        rejects most of them."""
        out = self.render(items, lights, ambient)
        W, H = self.intrinsics.width, self.intrinsics.height
        corners: dict[int, np.ndarray] = {}
        boxes = [self._screen_box(g, corners=corners) for g in groups]
        own = {id(it): self._screen_box([it], corners=corners) for it in items}
        keys = out.instance_id.astype(np.uint32) << np.uint32(16) | out.part_id  # the render's ids per pixel
        ids_of = {}  # (instance, part) -> the items that carry them
        for it in items:
            ids_of.setdefault((int(it.instance_id), int(it.part_id)), set()).add(id(it))
        masks, redraw, rects = [], [], []
        for k, (g, box) in enumerate(zip(groups, boxes, strict=True)):
            mask = np.zeros((H, W), bool)
            masks.append(mask)
            x0, y0, x1, y1 = box
            if x1 <= x0 or y1 <= y0:
                continue
            mine = {id(it) for it in g}
            pairs = {(int(it.instance_id), int(it.part_id)) for it in g}
            if mine - set(own) or (0, 0) in pairs or set().union(*(ids_of[p] for p in pairs)) != mine:
                redraw.append(k)  # not the render's items, or not told apart by its ids: drawn alone
                rects.append(box)
                continue
            near = [_intersect(box, b) for i, b in own.items() if i not in mine]
            near = [b for b in near if b is not None]
            sel = np.isin(keys[y0:y1, x0:x1], np.array([p[0] << 16 | p[1] for p in pairs], np.uint32))
            mask[y0:y1, x0:x1] = sel
            if near:
                redraw.append(k)
                rects.append((min(b[0] for b in near), min(b[1] for b in near), max(b[2] for b in near),
                              max(b[3] for b in near)))
        self._platform.make_current()
        for start in range(0, len(redraw), 32):
            chunk = redraw[start:start + 32]
            chunk_rects = rects[start:start + 32]
            bits, (ux, uy) = self._coverage_bits(self._fbo, self._proj_cv, (W, H), [groups[k] for k in chunk],
                                                 chunk_rects)
            for bit, (k, (x0, y0, x1, y1)) in enumerate(zip(chunk, chunk_rects, strict=True)):
                masks[k][y0:y1, x0:x1] = (bits[y0 - uy:y1 - uy, x0 - ux:x1 - ux] >> np.uint32(bit)) & np.uint32(1) > 0
        fulls = [_pixel_box(m, b) for m, b in zip(masks, boxes, strict=True)]
        return out, self._with_truncation(groups, masks, fulls, corners)

    def _screen_box(self, items: list[RenderItem], intrinsics: Intrinsics | None = None,
                    corners: dict[int, np.ndarray] | None = None) -> tuple[int, int, int, int]:
        """``(x0, y0, x1, y1)`` pixels (max exclusive, rows top-first) that hold every item: the
        projection of their bounding boxes' corners; the whole image if any corner is behind
        the near plane. Only this box is read back. ``intrinsics``: another camera (default ours);
        ``corners``: each item's camera-frame corners by ``id``, filled and reused (within one call)."""
        K = intrinsics or self.intrinsics
        W, H = K.width, K.height
        if not items:
            return 0, 0, 0, 0
        if corners is None:
            corners = {}
        for it in items:
            if id(it) not in corners:
                corners[id(it)] = apply(np.asarray(it.T_cam_obj, float), it.mesh.box_corners)
        corners = np.concatenate([corners[id(it)] for it in items])
        if (corners[:, 2] <= self.near).any():
            return 0, 0, W, H
        uv = K.project(corners)
        x0, y0 = np.clip(np.floor(uv.min(axis=0)) - 1, 0, [W, H]).astype(int)
        x1, y1 = np.clip(np.ceil(uv.max(axis=0)) + 2, 0, [W, H]).astype(int)
        return int(x0), int(y0), int(max(x1, x0)), int(max(y1, y0))

    def silhouettes(self, groups: list[list[RenderItem]]) -> list[Silhouette]:
        """Each group drawn alone into the id target, over its screen box only, no depth test: the
        pixels any of its triangles covers. Up to 32 groups share one pass: group ``k`` writes
        bit ``k`` and the target ORs the bits (a logic op), so overlapping groups keep their own
        pixels; each group's mask is its bit inside its own box. The image-sized pass uses the
        very projection and viewport of :meth:`render`, so its pixels are those a render of the
        group alone covers. Groups reaching past the image get a second pass on BOP's canvas
        (3 W x 3 H, principal point moved by (W, H)) that counts the pixels outside the image."""
        W, H = self.intrinsics.width, self.intrinsics.height
        self._platform.make_current()
        corners: dict[int, np.ndarray] = {}
        boxes = [self._screen_box(items, corners=corners) for items in groups]
        masks = [np.zeros((H, W), bool) for _ in groups]
        fulls: list[list[int] | None] = [None] * len(groups)  # each mask's pixel box
        drawn = [k for k, b in enumerate(boxes) if b[2] > b[0] and b[3] > b[1]]
        for start in range(0, len(drawn), 32):
            chunk = drawn[start:start + 32]
            bits, (ux, uy) = self._coverage_bits(self._fbo, self._proj_cv, (W, H), [groups[k] for k in chunk],
                                                 [boxes[k] for k in chunk])
            for bit, k in enumerate(chunk):
                x0, y0, x1, y1 = boxes[k]
                masks[k][y0:y1, x0:x1] = (bits[y0 - uy:y1 - uy, x0 - ux:x1 - ux] >> np.uint32(bit)) & np.uint32(1) > 0
                fulls[k] = _pixel_box(masks[k], boxes[k])
        return self._with_truncation(groups, masks, fulls, corners)

    def _with_truncation(self, groups: list[list[RenderItem]], masks: list[np.ndarray],
                         fulls: list[list[int] | None], corners: dict[int, np.ndarray]) -> list[Silhouette]:
        """The silhouettes of ``groups`` from their in-image ``masks`` and pixel boxes ``fulls``:
        groups reaching past the image drawn on BOP's canvas to count (and box) their outside
        pixels. ``corners``: as for :meth:`_screen_box`."""
        K = self.intrinsics
        W, H = K.width, K.height
        big = Intrinsics(K.fx, K.fy, K.cx + W, K.cy + H, 3 * W, 3 * H)
        out = []
        for items, mask, full in zip(groups, masks, fulls, strict=True):
            truncated = 0
            cb = self._screen_box(items, big, corners)
            if items and (cb[0] < W or cb[1] < H or cb[2] > 2 * W or cb[3] > 2 * H) and cb[2] > cb[0] \
                    and cb[3] > cb[1]:
                fbo = self._canvas_fbo((3 * W, 3 * H))
                proj = (big.gl_projection(self.near, self.far) @ T_GL_CV).astype(np.float32)
                cov = self._coverage(fbo, proj, (3 * W, 3 * H), items, cb)
                x0, y0 = cb[0] - W, cb[1] - H  # the crop's corner in image pixels
                ix0, iy0 = max(0, -x0), max(0, -y0)  # the image inside the crop
                ix1, iy1 = min(cov.shape[1], W - x0), min(cov.shape[0], H - y0)
                if ix1 > ix0 and iy1 > iy0:
                    cov[iy0:iy1, ix0:ix1] = False
                ys, xs = np.nonzero(cov)
                truncated = int(len(xs))
                if truncated:
                    lo = [int(xs.min()) + x0, int(ys.min()) + y0, int(xs.max()) + 1 + x0, int(ys.max()) + 1 + y0]
                    full = lo if full is None else [min(full[0], lo[0]), min(full[1], lo[1]),
                                                    max(full[2], lo[2]), max(full[3], lo[3])]
            out.append(Silhouette(mask, truncated, None if full is None else tuple(full)))
        return out

    def _coverage(self, fbo: int, proj_cv: np.ndarray, size: tuple[int, int], items: list[RenderItem],
                  box: tuple[int, int, int, int]) -> np.ndarray:
        """(y1 - y0, x1 - x0) bool: the pixels of ``box`` that ``items`` cover (ids target only)."""
        return self._coverage_bits(fbo, proj_cv, size, [items], [box])[0] > 0

    def _coverage_bits(self, fbo: int, proj_cv: np.ndarray, size: tuple[int, int],
                       groups: list[list[RenderItem]], boxes: list[tuple[int, int, int, int]]
                       ) -> tuple[np.ndarray, tuple[int, int]]:
        """``(bits, (x0, y0))``: uint32 over the union of ``boxes`` (its corner ``(x0, y0)``), bit
        ``k`` set where group ``k`` (at most 32) covers the pixel, each group drawn with the scissor
        at its own box (pixels outside every box are 0)."""
        W, H = size
        x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
        x1, y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)
        w, h = x1 - x0, y1 - y0
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
        GL.glViewport(0, 0, W, H)
        GL.glDrawBuffers(3, [GL.GL_NONE, GL.GL_NONE, GL.GL_COLOR_ATTACHMENT2])
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glEnable(GL.GL_SCISSOR_TEST)
        GL.glScissor(x0, H - y1, w, h)
        try:
            GL.glClearBufferuiv(GL.GL_COLOR, 2, np.zeros(4, np.uint32))
            GL.glEnable(GL.GL_COLOR_LOGIC_OP)
            GL.glLogicOp(GL.GL_OR)
            for bit, (items, (bx0, by0, bx1, by1)) in enumerate(zip(groups, boxes, strict=True)):
                GL.glScissor(bx0, H - by1, bx1 - bx0, by1 - by0)
                self._draw(items, proj_cv, (), (0.0, 0.0, 0.0), ids=(1 << bit, 0), prog=self._coverage_prog)
            crop = np.empty((h, w), np.uint32)
            GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
            GL.glReadBuffer(GL.GL_COLOR_ATTACHMENT2)
            _raw_read_pixels(x0, H - y1, w, h, GL.GL_RED_INTEGER, GL.GL_UNSIGNED_INT,
                             crop.ctypes.data_as(ctypes.c_void_p))
        finally:
            GL.glDisable(GL.GL_COLOR_LOGIC_OP)
            GL.glDisable(GL.GL_SCISSOR_TEST)
        return crop[::-1], (x0, y0)

    def _canvas_fbo(self, size: tuple[int, int]) -> int:
        """A framebuffer with only an id target (attachment 2, R32UI) of ``size`` (silhouettes)."""
        if self._canvas is not None and self._canvas[0] == size:
            return self._canvas[1]
        if self._canvas is not None:
            GL.glDeleteFramebuffers(1, [self._canvas[1]])
            GL.glDeleteRenderbuffers(1, [self._canvas[2]])
        fbo = GL.glGenFramebuffers(1)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
        rbo = GL.glGenRenderbuffers(1)
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rbo)
        GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_R32UI, size[0], size[1])
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT2, GL.GL_RENDERBUFFER, rbo)
        status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
        if status != GL.GL_FRAMEBUFFER_COMPLETE:
            raise RenderSetupError(f"silhouette framebuffer incomplete (status 0x{status:x})")
        self._canvas = (size, fbo, int(rbo))
        return fbo

    def _draw(self, items: list[RenderItem], proj_cv: np.ndarray, lights, ambient,
              T_view_cam: np.ndarray | None = None, ids: tuple[int, int] | None = None,
              prog: _Program | None = None) -> None:
        """Draw ``items`` with ``prog`` (default the main program); ``ids``: written to the id
        target instead of each item's (silhouettes). The depth and coverage programs take the
        position (and the ids) only."""
        prog = prog or self._prog
        u = prog.u
        GL.glUseProgram(prog.id)
        GL.glUniformMatrix4fv(u["u_proj_cv"], 1, GL.GL_TRUE, proj_cv)
        if prog in (self._depth_prog, self._coverage_prog):  # the position (and the ids) only
            for item in items:
                T = np.asarray(item.T_cam_obj, dtype=np.float64)
                if T_view_cam is not None:
                    T = T_view_cam @ T
                GL.glUniformMatrix4fv(u["u_T_cam_obj"], 1, GL.GL_TRUE, T.astype(np.float32))
                if u["u_ids"] >= 0:
                    GL.glUniform2ui(u["u_ids"], *(ids or (int(item.instance_id), int(item.part_id))))
                gpu = self._gpu(item.mesh)
                GL.glBindVertexArray(gpu.vao)
                GL.glDrawElements(GL.GL_TRIANGLES, gpu.count, GL.GL_UNSIGNED_INT, None)
            GL.glBindVertexArray(0)
            return
        lights = list(lights)[:MAX_LIGHTS]
        dirs = np.zeros((MAX_LIGHTS, 3), np.float32)
        rgbs = np.zeros((MAX_LIGHTS, 3), np.float32)
        for i, light in enumerate(lights):
            d = np.asarray(light.direction, dtype=np.float64)
            dirs[i] = d / np.linalg.norm(d)
            rgbs[i] = np.asarray(light.color, dtype=np.float64) * light.intensity
        GL.glUniform1i(u["u_num_lights"], len(lights))
        GL.glUniform3fv(u["u_light_dir"], MAX_LIGHTS, dirs)
        GL.glUniform3fv(u["u_light_rgb"], MAX_LIGHTS, rgbs)
        GL.glUniform3f(u["u_ambient"], *map(float, ambient))
        GL.glUniform1i(u["u_texture"], 0)
        GL.glActiveTexture(GL.GL_TEXTURE0)
        for item in items:
            gpu = self._gpu(item.mesh)
            T = np.asarray(item.T_cam_obj, dtype=np.float64)
            if T_view_cam is not None:
                T = T_view_cam @ T
            normal_cam = np.linalg.inv(T[:3, :3]).T
            GL.glUniformMatrix4fv(u["u_T_cam_obj"], 1, GL.GL_TRUE, T.astype(np.float32))
            GL.glUniformMatrix3fv(u["u_normal_cam"], 1, GL.GL_TRUE, normal_cam.astype(np.float32))
            has_nocs = item.T_nocs_obj is not None
            T_nocs = np.asarray(item.T_nocs_obj if has_nocs else np.eye(4), dtype=np.float32)
            GL.glUniformMatrix4fv(u["u_T_nocs_obj"], 1, GL.GL_TRUE, T_nocs)
            GL.glUniform1i(u["u_has_nocs"], int(has_nocs))
            GL.glUniform2ui(u["u_ids"], *(ids or (int(item.instance_id), int(item.part_id))))
            GL.glUniform1i(u["u_albedo_mode"], gpu.mode)
            GL.glUniform4f(u["u_base_color"], *map(float, gpu.base_color))
            if gpu.texture is not None:
                GL.glBindTexture(GL.GL_TEXTURE_2D, gpu.texture)
            GL.glBindVertexArray(gpu.vao)
            GL.glDrawElements(GL.GL_TRIANGLES, gpu.count, GL.GL_UNSIGNED_INT, None)
        GL.glBindVertexArray(0)

    def render_view_depth(self, items: list[RenderItem], T_view_cam: np.ndarray, half_extent: float,
                          size: int, near: float, far: float) -> np.ndarray:
        """Orthographic depth of ``items`` seen from a view frame (OpenCV-like: z along the view).

        The square view spans ``[-half_extent, half_extent]`` metres in x and y about the view
        frame's origin, ``size`` x ``size`` pixels, depth range ``[near, far]`` metres along z.
        Returns ``(size, size)`` float32 view-frame z in metres (NaN where nothing); the centre of
        pixel (u, v) (column, row) is at view ``x = (u + 0.5) * 2e / size - e``,
        ``y = (v + 0.5) * 2e / size - e`` with ``e = half_extent``. Used for shadow maps (the view
        looks along a light's direction).
        """
        self._platform.make_current()
        fbo = self._view_fbo(size)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
        GL.glViewport(0, 0, size, size)
        GL.glDrawBuffers(1, [GL.GL_COLOR_ATTACHMENT0])
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glDisable(GL.GL_SCISSOR_TEST)
        GL.glClearBufferfv(GL.GL_COLOR, 0, np.array([np.nan] * 4, np.float32))
        GL.glClearBufferfv(GL.GL_DEPTH, 0, np.ones(1, np.float32))
        e = float(half_extent)
        # clip <- OpenCV-like view: x/e, y flipped (GL y up; rows are read back top-first), z -> [-1, 1]
        proj = np.array([[1 / e, 0, 0, 0], [0, -1 / e, 0, 0],
                         [0, 0, 2 / (far - near), -(far + near) / (far - near)], [0, 0, 0, 1]], np.float32)
        self._draw(items, proj, (), (0.0, 0.0, 0.0), T_view_cam=np.asarray(T_view_cam, np.float64),
                   prog=self._depth_prog)
        z = np.empty((size, size), np.float32)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        GL.glReadBuffer(GL.GL_COLOR_ATTACHMENT0)
        _raw_read_pixels(0, 0, size, size, GL.GL_RED, GL.GL_FLOAT, z.ctypes.data_as(ctypes.c_void_p))
        return np.ascontiguousarray(z[::-1])

    def _view_fbo(self, size: int) -> int:
        if self._view is not None and self._view[0] == size:
            return self._view[1]
        if self._view is not None:
            GL.glDeleteFramebuffers(1, [self._view[1]])
            GL.glDeleteRenderbuffers(len(self._view[2]), self._view[2])
        fbo, rbos = _framebuffer(size, size, (GL.GL_R32F,))  # view-frame z and a depth buffer
        self._view = (size, fbo, rbos)
        return fbo

    def _read(self, W: int, H: int, box: tuple[int, int, int, int]) -> RenderOutput:
        """The maps, read back from the GPU inside ``box`` only (background elsewhere)."""
        rgb = np.zeros((H, W, 3), np.uint8)
        depth = np.full((H, W), np.nan, np.float32)
        instance = np.zeros((H, W), np.uint16)
        part = np.zeros((H, W), np.uint16)
        nocs = np.full((H, W, 3), np.nan, np.float32)
        x0, y0, x1, y1 = box
        w, h = x1 - x0, y1 - y0
        if w > 0 and h > 0:
            GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
            rgba = np.empty((h, w, 4), np.uint8)
            geom = np.empty((h, w, 4), np.float32)
            ids = np.empty((h, w, 2), np.uint32)
            gl_y = H - y1  # GL rows are bottom-first
            for attachment, out, fmt, gltype in (
                (GL.GL_COLOR_ATTACHMENT0, rgba, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE),
                (GL.GL_COLOR_ATTACHMENT1, geom, GL.GL_RGBA, GL.GL_FLOAT),
                (GL.GL_COLOR_ATTACHMENT2, ids, GL.GL_RG_INTEGER, GL.GL_UNSIGNED_INT),
            ):
                GL.glReadBuffer(attachment)
                _raw_read_pixels(x0, gl_y, w, h, fmt, gltype, out.ctypes.data_as(ctypes.c_void_p))
            rgb[y0:y1, x0:x1] = rgba[::-1, :, :3]
            depth[y0:y1, x0:x1] = geom[::-1, :, 3]
            nocs[y0:y1, x0:x1] = geom[::-1, :, :3]
            instance[y0:y1, x0:x1] = ids[::-1, :, 0]
            part[y0:y1, x0:x1] = ids[::-1, :, 1]
        return RenderOutput(rgb=rgb, depth=depth, instance_id=instance, part_id=part, nocs=nocs)

    def close(self) -> None:
        """Free the GPU buffers and the context."""
        if self._platform is None:
            return
        self._platform.make_current()
        for _, gpu in self._meshes.values():
            gpu.delete()
        self._meshes.clear()
        GL.glDeleteFramebuffers(1, [self._fbo])
        GL.glDeleteRenderbuffers(4, self._rbos)
        if self._view is not None:
            GL.glDeleteFramebuffers(1, [self._view[1]])
            GL.glDeleteRenderbuffers(len(self._view[2]), self._view[2])
        if self._canvas is not None:
            GL.glDeleteFramebuffers(1, [self._canvas[1]])
            GL.glDeleteRenderbuffers(1, [self._canvas[2]])
        context.release_platform(self._platform)
        self._platform = None
