"""Rasterising the simulated cameras with OpenGL on the CPU (Mesa's llvmpipe through EGL).

:class:`GLRenderer` draws the meshes of :mod:`hybrid_vs.sim.scene_mesh` (TinyRenderer's own
tessellation of the scene) with TinyRenderer's shading, and returns what
:func:`hybrid_vs.sim.camera_models.render` returns: ``(bgr, z_m, seg)``. The shading is
TinyRenderer's: ``intensity = ambient + min(diffuse * max(n.l, 0) + specular * max(r_z, 0)^shininess,
1 - ambient)`` with the normal ``n`` interpolated between the vertices and the light ``l`` fixed
in the world, and each channel ``floor(floor(255 intensity) * rgba)``; the background is white,
its depth ``far_m`` and its segmentation id -1.

Pixel (u, v) samples the ray through (u, v) of the pinhole model exactly (GL samples a pixel at
its centre, +0.5), and depth is the optical-axis z of the surface, interpolated perspective-
correctly (exact on every triangle). The first row read back is image row 0: the projection
maps image rows to window rows directly, so nothing is flipped.

One OpenGL context serves a process (:func:`context`). With ``threads`` llvmpipe rasterises on
that many threads (Mesa's LP_NUM_THREADS; 0 keeps Mesa's default, one per core). Units: m, px.
"""
from __future__ import annotations

import os
from typing import Optional, Sequence

import cv2
import numpy as np

from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.sim.scene_mesh import Shape

# TinyRenderer's defaults (pybullet's TinyRendererVisualShapeConverter, z up): the light comes
# from (-50, 30, 100), ambient 0.6, diffuse 0.35, specular 0.05.
DEFAULT_LIGHT_DIRECTION = (-50.0, 30.0, 100.0)
AMBIENT = 0.6
DIFFUSE = 0.35
SPECULAR = 0.05
SHININESS = 2.0  # TinyRenderer's specular exponent without a specular map

_VERTEX_SHADER = """
#version 330
uniform sampler2D poses;          // row s: world_T_shape of shape s, one column per texel
uniform mat4 optical_T_world;
uniform vec4 proj;                // clip x = proj.x x + proj.y z; clip y = proj.z y + proj.w z
uniform vec2 depth;               // clip z = depth.x z + depth.y; clip w = z
in vec3 in_pos;
in vec3 in_normal;
in float in_shape;
in vec4 in_rgba;
in float in_body;
out vec3 v_normal;
out float v_z;
flat out vec4 v_rgba;
flat out float v_body;
void main() {
    int s = int(in_shape + 0.5);
    mat4 m = mat4(texelFetch(poses, ivec2(0, s), 0), texelFetch(poses, ivec2(1, s), 0),
                  texelFetch(poses, ivec2(2, s), 0), texelFetch(poses, ivec2(3, s), 0));
    vec3 p = (optical_T_world * (m * vec4(in_pos, 1.0))).xyz;
    v_normal = mat3(m) * in_normal;
    v_z = p.z;
    v_rgba = in_rgba;
    v_body = in_body;
    gl_Position = vec4(proj.x * p.x + proj.y * p.z, proj.z * p.y + proj.w * p.z, depth.x * p.z + depth.y, p.z);
}
"""

# the exponent is a constant of the shader, so that the compiler turns the power into products
# (a power through exp2 and log2 is the dearest step of a fragment under llvmpipe)
_FRAGMENT_SHADER = """
#version 330
uniform vec3 light;               // unit vector toward the light, world
uniform vec4 shading;             // ambient, diffuse, specular (x, y, z)
const float shininess = %r;
in vec3 v_normal;
in float v_z;
flat in vec4 v_rgba;
flat in float v_body;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec2 out_data;   // z (m), minus the body id (the clear value 1 = nothing)
void main() {
    vec3 n = normalize(v_normal);
    vec3 r = normalize(n * (dot(n, light) * 2.0) - light);
    float spec = pow(max(r.z, 0.0), shininess);
    float diff = max(0.0, dot(n, light));
    float intensity = shading.x + min(diff * shading.y + spec * shading.z, 1.0 - shading.x);
    float grey = floor(255.0 * clamp(intensity, 0.0, 1.0));
    out_color = vec4(floor(grey * v_rgba.bgr) / 255.0, 1.0);   // BGR, as OpenCV
    out_data = vec2(v_z, -v_body);
}
""" % SHININESS

_CONTEXT = None


def context(threads: int = 0):
    """The process's OpenGL context (moderngl, EGL without a display), made on first use."""
    global _CONTEXT
    if _CONTEXT is None:
        if threads > 0:
            os.environ["LP_NUM_THREADS"] = str(int(threads))
        os.environ.setdefault("EGL_PLATFORM", "surfaceless")
        import moderngl  # imported here: only the GL path needs it
        try:
            _CONTEXT = moderngl.create_standalone_context(backend="egl")
        except Exception as err:  # moderngl raises a bare Exception; say what to do about it
            raise RuntimeError("renderer gl: no OpenGL context through EGL (Debian: libegl1 libegl-mesa0 "
                               "libgl1-mesa-dri, which make setup installs), or set renderer: tinyrenderer "
                               f"in config/sim.yaml: {err}") from err
    return _CONTEXT


def clip_coefficients(intr: PinholeIntrinsics, near_m: float,
                      far_m: float) -> tuple[tuple[float, ...], tuple[float, float]]:
    """(proj, depth) of the vertex shader: pixel (u, v) centre maps to window (u + 0.5, v + 0.5)."""
    if not 0.0 < near_m < far_m:
        raise ValueError(f"clip_coefficients: need 0 < near_m < far_m, got {near_m}, {far_m}")
    w, h = float(intr.width), float(intr.height)
    proj = (2.0 * intr.fx / w, 2.0 * (intr.cx + 0.5) / w - 1.0, 2.0 * intr.fy / h, 2.0 * (intr.cy + 0.5) / h - 1.0)
    depth = ((far_m + near_m) / (far_m - near_m), -2.0 * far_m * near_m / (far_m - near_m))
    return proj, depth


class GLRenderer:
    """Draws a fixed set of shapes (moving as the poses given to :meth:`render`) into images."""

    def __init__(self, shapes: Sequence[Shape], light_direction: Optional[Sequence[float]] = None,
                 threads: int = 0) -> None:
        import moderngl
        self.ctx = context(threads)
        self.shapes = list(shapes)
        light = np.asarray(DEFAULT_LIGHT_DIRECTION if light_direction is None else light_direction, dtype=float)
        self.light = light / np.linalg.norm(light)
        self.prog = self.ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
        self.prog["light"].value = tuple(float(x) for x in self.light)
        self.prog["shading"].value = (AMBIENT, DIFFUSE, SPECULAR, SHININESS)
        self.prog["poses"].value = 0
        rows, indices, base = [], [], 0
        for index, s in enumerate(self.shapes):   # indexed: each vertex shaded once per frame
            n = len(s.vertices)
            rows.append(np.hstack([s.vertices, s.normals, np.full((n, 1), index),
                                   np.tile(np.asarray(s.rgba), (n, 1)), np.full((n, 1), s.body)]))
            indices.append(s.triangles.reshape(-1) + base)
            base += n
        data = np.vstack(rows).astype(np.float32) if rows else np.zeros((0, 12), np.float32)
        self.vertex_count = len(data)
        self._vbo = self.ctx.buffer(data.tobytes()) if len(data) else None
        self._ibo = self.ctx.buffer(np.concatenate(indices).astype(np.uint32).tobytes()) if len(data) else None
        self._vao = (self.ctx.vertex_array(self.prog, [(self._vbo, "3f 3f 1f 4f 1f", "in_pos", "in_normal", "in_shape",
                                                         "in_rgba", "in_body")], index_buffer=self._ibo,
                                           index_element_size=4) if self._vbo is not None else None)
        self._poses = self.ctx.texture((4, max(1, len(self.shapes))), 4, dtype="f4")
        self._poses.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._targets: dict[tuple[int, int], tuple] = {}

    def _target(self, width: int, height: int) -> tuple:
        key = (width, height)
        if key not in self._targets:
            color = self.ctx.renderbuffer((width, height), 4, dtype="f1")
            data = self.ctx.renderbuffer((width, height), 2, dtype="f4")
            depth = self.ctx.depth_renderbuffer((width, height))
            # read back with all of each attachment's components: mesa converts on the CPU when
            # a read asks for fewer (RGB of RGBA, R of RG) and that costs 5-8 times the copy
            self._targets[key] = (self.ctx.framebuffer(color_attachments=[color, data], depth_attachment=depth),
                                  np.empty((height, width, 2), np.float32), np.empty((height, width, 4), np.uint8))
        return self._targets[key]

    def render(self, world_T_shapes: np.ndarray, intr: PinholeIntrinsics, world_T_optical: np.ndarray,
               near_m: float, far_m: float,
               colour: bool = True) -> tuple[Optional[np.ndarray], np.ndarray, np.ndarray]:
        """``(bgr, z_m, seg)`` of the shapes at ``world_T_shapes`` (S, 4, 4) seen from
        ``world_T_optical`` (4x4): uint8 (H, W, 3), float32 (H, W) optical-axis depth (m, ``far_m``
        where nothing is seen) and int32 (H, W) pybullet body ids (-1 = background). With
        ``colour`` False only the depth is read back: ``(None, z_m, empty)``."""
        poses = np.asarray(world_T_shapes, dtype=np.float64)
        if poses.shape != (len(self.shapes), 4, 4):
            raise ValueError(f"GLRenderer.render: expected ({len(self.shapes)}, 4, 4) poses, got {poses.shape}")
        fbo, data, bgra = self._target(intr.width, intr.height)
        if self._vao is not None:
            # texel (column c, row s) = column c of shape s's matrix
            self._poses.write(np.ascontiguousarray(poses.transpose(0, 2, 1), dtype=np.float32).tobytes())
            optical_T_world = np.linalg.inv(np.asarray(world_T_optical, dtype=np.float64))
            self.prog["optical_T_world"].write(optical_T_world.T.astype(np.float32).tobytes())
            proj, depth = clip_coefficients(intr, near_m, far_m)
            self.prog["proj"].value = proj
            self.prog["depth"].value = depth
        fbo.use()
        if colour:
            fbo.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)   # white, and "nothing seen" in the data
        else:
            fbo.clear(float(far_m), 1.0, 1.0, 1.0, depth=1.0)   # the depth alone: far_m where nothing is seen
        if self._vao is not None:
            import moderngl
            self.ctx.enable(moderngl.DEPTH_TEST)
            self._poses.use(0)
            self._vao.render()
        fbo.read_into(data, components=2, attachment=1, dtype="f4")
        if not colour:
            return None, np.ascontiguousarray(data[..., 0]), np.empty((0, 0), np.int32)
        fbo.read_into(bgra, components=4, attachment=0)
        bgr = cv2.cvtColor(bgra, cv2.COLOR_BGRA2BGR)
        seg = np.negative(data[..., 1]).astype(np.int32)
        z_m = np.ascontiguousarray(data[..., 0])
        np.copyto(z_m, np.float32(far_m), where=seg < 0)
        return bgr, z_m, seg

    def release(self) -> None:
        """Free the GL objects (the context stays for the process)."""
        for fbo, *_ in self._targets.values():
            fbo.release()
        self._targets = {}
        for obj in (self._vao, self._vbo, self._ibo, self._poses, self.prog):
            if obj is not None:
                obj.release()
        self._vao = self._vbo = self._ibo = None

