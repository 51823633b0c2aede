"""The triangle meshes that pybullet's TinyRenderer draws, taken from a pybullet client.

TinyRenderer does not draw a primitive (box, sphere, cylinder, capsule) as the exact solid: it
draws a sphere, a cylinder or a capsule as the convex hull of the shape's support points in 42
fixed directions (Bullet's ``btShapeHull``: the 12 vertices of an icosahedron with a vertex on
each pole and the 30 midpoints of its edges, pushed to the unit sphere), with a collision margin
of 1 mm on cylinders and capsules, and with each vertex's normal along the vertex's position in
the shape frame (smooth shading); a box is drawn flat, one normal per face. :func:`scene_shapes`
rebuilds those hulls, so that another renderer of the same meshes (:mod:`hybrid_vs.sim.gl_render`)
produces the same sensors: the same silhouettes, depths and shading.

A mesh shape (``GEOM_MESH``, a file) or a textured shape cannot be rebuilt: the file is gone
after loading, and its texture lives inside pybullet. :func:`scene_shapes` then raises
:class:`UnsupportedScene`, and the caller renders that world with TinyRenderer.

Units: m; poses are 4x4 transforms ``world_T_shape``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pybullet as pb
from scipy.spatial import ConvexHull

from hybrid_vs.transforms import make_transform, matrix_from_quaternion

CONVEX_MARGIN_M = 0.001     # TinyRenderer's margin on cylinders and capsules (support + margin * dir)
CYLINDER_STEPS = 32         # points on each cap circle of a cylinder or capsule


class UnsupportedScene(ValueError):
    """The world holds a shape that only TinyRenderer can draw (a mesh file or a texture)."""


def _icosphere_directions() -> np.ndarray:
    """The 42 unit directions of btShapeHull (float64 (42, 3)): an icosahedron with vertices at
    the poles (z = +-1) and two rings of five at z = +-1/sqrt(5) (the lower ring at azimuths
    -36 + 72 k deg, the upper at 72 k deg), plus its 30 edge midpoints normalised. Exact zeros
    stay exact (ties in a cylinder's support are broken toward its first point, as Bullet's)."""
    z_ring = 1.0 / math.sqrt(5.0)
    r_ring = 2.0 / math.sqrt(5.0)
    verts = [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0)]
    for k in range(5):
        a = math.radians(72.0 * k)
        verts.append((r_ring * math.cos(a), r_ring * math.sin(a), z_ring))
    for k in range(5):
        a = math.radians(-36.0 + 72.0 * k)
        verts.append((r_ring * math.cos(a), r_ring * math.sin(a), -z_ring))
    v = np.array(verts)
    d2 = ((v[:, None, :] - v[None, :, :]) ** 2).sum(-1)
    edge2 = d2[d2 > 1e-9].min()
    mids = []
    for i in range(len(v)):
        for j in range(i + 1, len(v)):
            if abs(d2[i, j] - edge2) < 1e-6:
                m = v[i] + v[j]
                mids.append(m / np.linalg.norm(m))
    out = np.vstack([v, np.array(mids)])
    out[np.abs(out) < 1e-12] = 0.0
    return out


_DIRECTIONS = _icosphere_directions()


def _support_hull(points: np.ndarray, directions: np.ndarray, margin: float) -> np.ndarray:
    """Support points of the convex set ``points`` (N, 3) in ``directions`` (first maximum on
    ties), each pushed by ``margin`` along its direction; duplicates removed."""
    dots = directions @ points.T
    best = points[np.argmax(dots, axis=1)]
    best = best + margin * directions
    return np.unique(np.round(best, 12), axis=0)


def _hull_mesh(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), triangles (T, 3) int) of the convex hull of ``vertices``."""
    hull = ConvexHull(vertices)
    used = np.unique(hull.simplices)
    remap = -np.ones(len(vertices), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[hull.simplices]


def _smooth(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A mesh whose vertex normals point along the vertices' positions (TinyRenderer's hulls)."""
    return vertices, triangles, vertices / np.maximum(np.linalg.norm(vertices, axis=1, keepdims=True), 1e-12)


def _box(half: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box of half extents ``half`` (m): 6 faces of 4 vertices, each with the face's normal."""
    vertices, normals, triangles = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            base = len(vertices)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                vertices.append((normal + a * u + b * v) * half)
                normals.append(normal)
            triangles += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(vertices), np.array(triangles), np.array(normals)


def primitive_mesh(geometry: int, dimensions: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TinyRenderer's mesh of a primitive in the shape frame: vertices (V, 3) m, triangles (T, 3)
    and vertex normals (V, 3).

    ``geometry`` is pybullet's GEOM_BOX (dimensions: full extents), GEOM_SPHERE (radius),
    GEOM_CYLINDER or GEOM_CAPSULE (length, radius; along z)."""
    if geometry == pb.GEOM_BOX:
        return _box(0.5 * np.asarray(dimensions[:3], dtype=float))
    if geometry == pb.GEOM_SPHERE:
        return _smooth(*_hull_mesh(float(dimensions[0]) * _DIRECTIONS))
    if geometry in (pb.GEOM_CYLINDER, pb.GEOM_CAPSULE):
        length, radius = float(dimensions[0]), float(dimensions[1])
        pts = []
        for i in range(CYLINDER_STEPS):
            a = 2.0 * math.pi * i / CYLINDER_STEPS
            pts.append((radius * math.sin(a), radius * math.cos(a), 0.5 * length))
            pts.append((radius * math.sin(a), radius * math.cos(a), -0.5 * length))
        if geometry == pb.GEOM_CAPSULE:
            pts += [(0.0, 0.0, 0.5 * length + radius), (0.0, 0.0, -0.5 * length - radius)]
        return _smooth(*_hull_mesh(_support_hull(np.array(pts), _DIRECTIONS, CONVEX_MARGIN_M)))
    raise UnsupportedScene(f"visual geometry type {geometry} is not a primitive")


@dataclass(frozen=True)
class Shape:
    """One visual shape: its body and link (-1 = base), ``link_T_shape`` (4x4), mesh in the shape
    frame (vertices (V, 3) m, triangles (T, 3)), vertex normals (V, 3) and rgba in [0, 1]."""

    body: int
    link: int
    link_T_shape: np.ndarray
    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    rgba: tuple[float, float, float, float]


def scene_shapes(client: int) -> list[Shape]:
    """Every visual shape of every body in pybullet client ``client``, as TinyRenderer meshes it.

    Raises UnsupportedScene for a mesh file or a textured shape."""
    shapes = []
    for index in range(pb.getNumBodies(physicsClientId=client)):
        body = pb.getBodyUniqueId(index, physicsClientId=client)
        for data in pb.getVisualShapeData(body, flags=pb.VISUAL_SHAPE_DATA_TEXTURE_UNIQUE_IDS,
                                           physicsClientId=client):
            _, link, geometry, dims, mesh_file, pos, orn, rgba = data[:8]
            texture = data[8] if len(data) > 8 else -1
            if geometry == pb.GEOM_MESH or mesh_file:
                mesh_name = mesh_file.decode(errors="replace")
                raise UnsupportedScene(f"body {body} link {link}: a mesh shape ({mesh_name!r})")
            if texture is not None and texture >= 0:
                raise UnsupportedScene(f"body {body} link {link}: a textured shape")
            vertices, triangles, normals = primitive_mesh(geometry, dims)
            shapes.append(Shape(body, link, make_transform(matrix_from_quaternion(orn), pos), vertices, triangles,
                                normals, tuple(float(c) for c in rgba)))
    return shapes


def link_frames(client: int, shapes: Sequence[Shape]) -> np.ndarray:
    """world_T_shape (S, 4, 4) of ``shapes`` at the client's current state (URDF link frames,
    the base's from its centre of mass and local inertial frame)."""
    frames: dict[tuple[int, int], np.ndarray] = {}
    by_body: dict[int, set[int]] = {}
    for s in shapes:
        by_body.setdefault(s.body, set()).add(s.link)
    for body, links in by_body.items():
        if -1 in links:
            pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=client)
            dyn = pb.getDynamicsInfo(body, -1, physicsClientId=client)
            world_T_com = make_transform(matrix_from_quaternion(orn), pos)
            link_T_com = make_transform(matrix_from_quaternion(dyn[4]), dyn[3])
            frames[(body, -1)] = world_T_com @ np.linalg.inv(link_T_com)
        others = sorted(link for link in links if link >= 0)
        if others:
            states = pb.getLinkStates(body, others, computeForwardKinematics=True, physicsClientId=client)
            for link, state in zip(others, states):
                frames[(body, link)] = make_transform(matrix_from_quaternion(state[5]), state[4])
    return np.stack([frames[(s.body, s.link)] @ s.link_T_shape for s in shapes]) if shapes else np.zeros((0, 4, 4))
