"""The calibration targets in the simulated cell: the orange spherical marker and the AprilGrid
lying on the table top (hybrid_vs.calibration.solve.AprilGrid).

Both are meshes written as OBJ files: pybullet's ``GEOM_SPHERE`` is drawn as a coarse polyhedron
(its faces lie on average 2.2 mm inside a 5 cm sphere, which biases a known-radius fit by ~3 mm),
and its ``GEOM_BOX`` has texture coordinates that do not map an image onto a face. The board is
a thin box whose top face carries the board image.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Sequence

import cv2
import pybullet as pb

from hybrid_vs.calibration.procedure import MARKER_RADIUS_M  # the marker as made: the radius the procedure knows
from hybrid_vs.calibration.solve import AprilGrid
from hybrid_vs.sim.props import Prop

__all__ = ["MARKER_RADIUS_M", "MARKER_RGBA", "MARKER_SEGMENTS", "make_marker", "sphere_obj", "add_aprilgrid",
           "make_aprilgrid", "aprilgrid_obj"]

MARKER_RGBA = (1.0, 0.5, 0.05, 1.0)       # orange: config/targets.yaml profile `marker`
_BOARD_PX_PER_CELL = 16                   # texture resolution: px per 1/8 of a tag edge
MARKER_SEGMENTS = (64, 32)                # sphere mesh: segments around, from pole to pole


def sphere_obj(radius_m: float, segments: tuple[int, int] = MARKER_SEGMENTS) -> str:
    """OBJ text of a UV sphere of ``radius_m`` (m) centred at the origin, with ``segments``
    (around, pole to pole) and smooth normals. Its vertices lie at the radius that makes the
    mean distance of its faces from the centre ``radius_m`` (the faces' sag is ~0.1 mm)."""
    n_lon, n_lat = segments
    # A face of angular size a x b sags by ~ r (a^2 + b^2) / 24 on average: compensate.
    a, b = 2.0 * math.pi / n_lon, math.pi / n_lat
    r = radius_m / (1.0 - (a * a + b * b) / 24.0)
    lines, normals = [], []
    for i in range(1, n_lat):
        theta = math.pi * i / n_lat
        for j in range(n_lon):
            phi = 2.0 * math.pi * j / n_lon
            n = (math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta))
            normals.append(n)
            lines.append(f"v {r * n[0]:.9g} {r * n[1]:.9g} {r * n[2]:.9g}")
    lines += [f"v 0 0 {r:.9g}", f"v 0 0 {-r:.9g}"]
    normals += [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0)]
    lines += [f"vn {n[0]:.9g} {n[1]:.9g} {n[2]:.9g}" for n in normals]
    top, bottom = (n_lat - 1) * n_lon + 1, (n_lat - 1) * n_lon + 2

    def idx(i: int, j: int) -> int:  # ring i (1..n_lat-1), segment j: 1-based OBJ index
        return (i - 1) * n_lon + (j % n_lon) + 1

    faces = []
    for j in range(n_lon):
        faces.append((top, idx(1, j), idx(1, j + 1)))
        faces.append((bottom, idx(n_lat - 1, j + 1), idx(n_lat - 1, j)))
        for i in range(1, n_lat - 1):
            faces.append((idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)))
            faces.append((idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)))
    lines += ["f " + " ".join(f"{k}//{k}" for k in face) for face in faces]
    return "\n".join(lines) + "\n"


def make_marker(client: int, radius_m: float = MARKER_RADIUS_M, rgba: Sequence[float] = MARKER_RGBA) -> Prop:
    """The spherical calibration marker (radius ``radius_m`` m, matte orange; a fine mesh, see
    the module doc), parked under the floor; kinematic (placed with SimWorld.place), without
    collision shape, so that it never pushes anything."""
    with tempfile.TemporaryDirectory(prefix="hybrid_vs_marker_") as tmp:
        obj = Path(tmp) / "marker.obj"
        obj.write_text(sphere_obj(radius_m), encoding="utf-8")
        visual = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), rgbaColor=list(rgba), physicsClientId=client)
    body = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                              basePosition=[0.0, 0.0, -5.0], physicsClientId=client)
    return Prop("marker", body)


def aprilgrid_obj(width_m: float, height_m: float, thickness_m: float, white_uv: tuple[float, float]) -> str:
    """OBJ text of a box ``width_m`` x ``height_m`` x ``thickness_m`` (m) whose top face (z = 0)
    maps the whole texture with its top row at +y and left column at -x (OBJ's v = 1 is the
    image's top row), and whose other faces sample the texture at ``white_uv``."""
    hx, hy, t = width_m / 2.0, height_m / 2.0, thickness_m
    v = [(-hx, -hy, 0.0), (hx, -hy, 0.0), (hx, hy, 0.0), (-hx, hy, 0.0),
         (-hx, -hy, -t), (hx, -hy, -t), (hx, hy, -t), (-hx, hy, -t)]
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", f"vt {white_uv[0]:.9g} {white_uv[1]:.9g}"]
    lines += ["vn 0 0 1", "vn 0 0 -1", "vn 1 0 0", "vn -1 0 0", "vn 0 1 0", "vn 0 -1 0"]
    lines += ["f 1/1/1 2/2/1 3/3/1", "f 1/1/1 3/3/1 4/4/1"]                 # top (textured)
    sides = [((5, 8, 7, 6), 2), ((2, 6, 7, 3), 3), ((1, 4, 8, 5), 4), ((4, 3, 7, 8), 5), ((1, 5, 6, 2), 6)]
    for (a, b, c, d), n in sides:
        lines += [f"f {a}/5/{n} {b}/5/{n} {c}/5/{n}", f"f {a}/5/{n} {c}/5/{n} {d}/5/{n}"]
    return "\n".join(lines) + "\n"


def add_aprilgrid(client: int, grid: AprilGrid, table_top_z: float = 0.0,
                  xy: Sequence[float] = (0.0, 0.0), yaw_rad: float = 0.0) -> int:
    """Lay ``grid`` face up on the table top (at height ``table_top_z`` m): a box of the board's
    size and ``grid.thickness_m`` whose printed face is at ``table_top_z + thickness``, centred
    at ``xy`` (m) and turned by ``yaw_rad`` about z. With the defaults the board frame is world
    raised by the thickness (board x = world x, y = world y). Returns the pybullet body id."""
    width_m, height_m = grid.size_m
    ppm = grid.default_px_per_m(_BOARD_PX_PER_CELL)
    image = grid.image(ppm)
    margin_uv = (0.5 / image.shape[1], 1.0 - 0.5 / image.shape[0])   # the top-left texel: white margin
    with tempfile.TemporaryDirectory(prefix="hybrid_vs_aprilgrid_") as tmp:
        png = Path(tmp) / "aprilgrid.png"
        obj = Path(tmp) / "aprilgrid.obj"
        cv2.imwrite(str(png), cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
        obj.write_text(aprilgrid_obj(width_m, height_m, grid.thickness_m, margin_uv), encoding="utf-8")
        visual = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), rgbaColor=[1.0, 1.0, 1.0, 1.0],
                                      physicsClientId=client)
        texture = pb.loadTexture(str(png), physicsClientId=client)
    top = table_top_z + grid.thickness_m
    quat = pb.getQuaternionFromEuler([0.0, 0.0, float(yaw_rad)])
    body = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                              basePosition=[float(xy[0]), float(xy[1]), top], baseOrientation=quat,
                              physicsClientId=client)
    pb.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=[1.0, 1.0, 1.0, 1.0], physicsClientId=client)
    return body


def make_aprilgrid(client: int, grid: AprilGrid | None = None, table_top_z: float = 0.0) -> Prop:
    """:func:`add_aprilgrid` as a Prop named 'aprilgrid' (the default :class:`AprilGrid`,
    centred and aligned with world on the table top), for SimWorld's PROP_BUILDERS. Its body
    origin is the centre of the printed face: place it at z = table top + thickness."""
    return Prop("aprilgrid", add_aprilgrid(client, AprilGrid() if grid is None else grid, table_top_z))
