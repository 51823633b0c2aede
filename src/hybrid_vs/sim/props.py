"""The things in the cell besides the workcell URDF: the paper's targets (its Fig. 5), the green
cube to deliver, and the demonstrator's body. Each is a pybullet multibody built from primitives.

Colours are what the trackers' Lab profiles (config/targets.yaml) are tuned to; sizes are the
paper's (ball radius 0.04 m, smiley face 0.20 m wide).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pybullet as pb

from hybrid_vs.transforms import look_at_rotation, quaternion_from_matrix

IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


@dataclass
class Prop:
    """A body in the scene: its pybullet id, whether physics moves it, and whether it is glossy
    (the depth sensors' error model treats glossy pixels differently)."""

    name: str
    body_id: int
    dynamic: bool = False
    glossy: bool = False
    extra_ids: list[int] = field(default_factory=list)  # bodies moved with it (the person's limbs)


def _visual(client: int, kind: int, rgba: Sequence[float], **kwargs) -> int:
    return pb.createVisualShape(kind, rgbaColor=list(rgba), physicsClientId=client, **kwargs)


def _collision(client: int, kind: int, **kwargs) -> int:
    return pb.createCollisionShape(kind, physicsClientId=client, **kwargs)


def _compound(client: int, parts: Sequence[dict], mass: float, position: Sequence[float],
              collide: bool = True) -> int:
    """One multibody from parts: dicts with kind, rgba, xyz (in the body), orn and shape kwargs.
    The first part is the base; the others are fixed links."""
    vis, col = [], []
    for k, part in enumerate(parts):
        kwargs = dict(part["shape"])
        frame = {}
        if k == 0:  # the base's offset goes into its shapes' frames
            frame = {"Position": list(part.get("xyz", (0.0, 0.0, 0.0))),
                     "Orientation": list(part.get("orn", IDENTITY_QUAT))}
        vis.append(_visual(client, part["kind"], part["rgba"],
                           **{f"visualFrame{key}": val for key, val in frame.items()}, **kwargs))
        if collide:
            ckw = dict(kwargs)
            if part["kind"] == pb.GEOM_CYLINDER:
                ckw["height"] = ckw.pop("length")
            col.append(_collision(client, part["kind"],
                                  **{f"collisionFrame{key}": val for key, val in frame.items()}, **ckw))
        else:
            col.append(-1)
    links = parts[1:]
    n = len(links)
    return pb.createMultiBody(
        baseMass=mass, baseCollisionShapeIndex=col[0], baseVisualShapeIndex=vis[0],
        basePosition=list(position),
        linkMasses=[0.0] * n, linkCollisionShapeIndices=col[1:], linkVisualShapeIndices=vis[1:],
        linkPositions=[list(p.get("xyz", (0.0, 0.0, 0.0))) for p in links],
        linkOrientations=[list(p.get("orn", IDENTITY_QUAT)) for p in links],
        linkInertialFramePositions=[[0.0, 0.0, 0.0]] * n,
        linkInertialFrameOrientations=[list(IDENTITY_QUAT)] * n, linkParentIndices=[0] * n,
        linkJointTypes=[pb.JOINT_FIXED] * n, linkJointAxis=[[0.0, 0.0, 1.0]] * n, physicsClientId=client)


def _cylinder_segments(radius: float, length: float, rgba, segments: int = 3) -> list[dict]:
    """A cylinder along z, centred at the origin, as ``segments`` shorter ones (cheaper to render:
    see hybrid_vs.description.render_urdf)."""
    seg = length / segments
    return [{"kind": pb.GEOM_CYLINDER, "rgba": rgba, "shape": {"radius": radius, "length": seg},
             "xyz": (0.0, 0.0, -length / 2 + seg * (k + 0.5))} for k in range(segments)]


def _quat_z_to(direction: Sequence[float]) -> tuple[float, ...]:
    """Quaternion turning +z onto ``direction``."""
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    r = look_at_rotation(d, up)  # x = d
    r = r[:, [1, 2, 0]]          # make z = d
    return tuple(quaternion_from_matrix(r))


# Face normals of the flat targets point along +x of the body; the cylinder's axis is z.
_X_AXIS_QUAT = _quat_z_to((1.0, 0.0, 0.0))


BALL_RADIUS_M = 0.04


def make_ball(client: int, radius: float = BALL_RADIUS_M, rgba=(0.85, 0.05, 0.05, 1.0)) -> Prop:
    """The red ball (radius 0.04 m), glossy."""
    body = _compound(client, [{"kind": pb.GEOM_SPHERE, "rgba": rgba, "shape": {"radius": radius}}],
                     mass=0.0, position=(0, 0, -5))
    return Prop("ball", body, glossy=True)


def make_bullseye(client: int, radius: float = 0.075, ring_thickness: float = 0.002) -> Prop:
    """A bulls-eye: alternating white and red rings, the red centre on top, facing the body's +x.
    The body origin is the centre of its front face (what the pointer touches)."""
    colours = [(0.95, 0.95, 0.95, 1.0), (0.85, 0.05, 0.05, 1.0)]
    n_rings = 4
    rings = []
    for k in range(n_rings):  # k = 0: the outer (white) disk at the back; k = n - 1: the red centre in front
        r = radius * (n_rings - k) / n_rings
        x = -ring_thickness * (n_rings - k - 0.5)
        rings.append({"kind": pb.GEOM_CYLINDER, "rgba": colours[k % 2],
                      "shape": {"radius": r, "length": ring_thickness}, "xyz": (x, 0, 0), "orn": _X_AXIS_QUAT})
    body = _compound(client, rings, mass=0.0, position=(0, 0, -5), collide=False)
    return Prop("bullseye", body)


SMILEY_BOX_M = 0.26
SMILEY_MOUTH_IN_BOX = (SMILEY_BOX_M / 2 + 0.003, 0.0, -0.04)  # the mouth's centre, box frame (m)
SMILEY_MOUTH_HALF_M = (0.035, 0.012)                          # its half width and half height (m)
SMILEY_MOUTH_THICK_M = 0.003                                    # its thickness (m), proud of the face
PEDESTAL_M = (0.20, 0.20, 0.42)                                 # the box's stand: x, y, height


def make_pedestal(client: int) -> Prop:
    """A static grey stand for the smiley box; its origin is the centre of its top face."""
    x, y, z = PEDESTAL_M
    body = _compound(client, [{"kind": pb.GEOM_BOX, "rgba": (0.5, 0.5, 0.52, 1.0),
                               "shape": {"halfExtents": [x / 2, y / 2, z / 2]}, "xyz": (0, 0, -z / 2)}],
                     mass=0.0, position=(0, 0, -5))
    pb.changeDynamics(body, -1, lateralFriction=0.6, physicsClientId=client)
    return Prop("pedestal", body)


OCCLUDER_M = (0.25, 0.45, 1.0)  # a person's torso passing through the cell: depth, width, height


def make_occluder(client: int) -> Prop:
    """A torso-sized dark box with no collision (it passes through the arm), parked until a fault
    moves it between a camera and the target; its origin is its centre."""
    x, y, z = OCCLUDER_M
    visual = _visual(client, pb.GEOM_BOX, (0.25, 0.25, 0.3, 1.0), halfExtents=[x / 2, y / 2, z / 2])
    body = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                              basePosition=(0, 0, -5), physicsClientId=client)
    return Prop("occluder", body)


def make_smiley_box(client: int, box_size: float = SMILEY_BOX_M, face_width: float = 0.20) -> Prop:
    """A cardboard box with a 20 cm smiley face printed on its +x side; dynamic (it can be pushed)."""
    h = box_size / 2
    face_r = face_width / 2
    parts = [
        {"kind": pb.GEOM_BOX, "rgba": (0.72, 0.58, 0.40, 1.0), "shape": {"halfExtents": [h, h, h]}},
        {"kind": pb.GEOM_CYLINDER, "rgba": (0.98, 0.85, 0.10, 1.0),
         "shape": {"radius": face_r, "length": 0.002}, "xyz": (h + 0.001, 0, 0), "orn": _X_AXIS_QUAT},
    ]
    for side in (-1, 1):
        parts.append({"kind": pb.GEOM_CYLINDER, "rgba": (0.05, 0.05, 0.05, 1.0),
                      "shape": {"radius": 0.012, "length": 0.002},
                      "xyz": (h + 0.003, side * 0.035, 0.035), "orn": _X_AXIS_QUAT})
    # The mouth: a dark red ellipse-ish bar, the straw's goal.
    parts.append({"kind": pb.GEOM_BOX, "rgba": (0.60, 0.0, 0.12, 1.0),
                  "shape": {"halfExtents": [SMILEY_MOUTH_THICK_M / 2, *SMILEY_MOUTH_HALF_M]},
                  "xyz": SMILEY_MOUTH_IN_BOX})
    body = _compound(client, parts, mass=0.6, position=(0, 0, -5))
    pb.changeDynamics(body, -1, lateralFriction=0.6, physicsClientId=client)
    return Prop("smiley", body, dynamic=True)


PALM_HALF_M = (0.05, 0.045, 0.012)  # the palm box's half extents (m): x, y, and its top above the origin
CUBE_M = 0.04


def make_hand(client: int) -> Prop:
    """A pink-gloved hand, palm up, with a blue circle on the palm (the EinH target)."""
    pink = (0.95, 0.45, 0.70, 1.0)
    parts = [{"kind": pb.GEOM_BOX, "rgba": pink, "shape": {"halfExtents": list(PALM_HALF_M)}}]
    for y in (-0.03, -0.01, 0.01, 0.03):
        parts.append({"kind": pb.GEOM_BOX, "rgba": pink, "shape": {"halfExtents": [0.035, 0.008, 0.008]},
                      "xyz": (-0.085, y, 0.004)})
    parts.append({"kind": pb.GEOM_BOX, "rgba": pink, "shape": {"halfExtents": [0.025, 0.009, 0.009]},
                  "xyz": (0.0, 0.06, 0.005)})
    parts.append({"kind": pb.GEOM_CYLINDER, "rgba": (0.10, 0.25, 0.90, 1.0),
                  "shape": {"radius": 0.025, "length": 0.002}, "xyz": (0.0, 0.0, 0.0125)})
    body = _compound(client, parts, mass=0.0, position=(0, 0, -5))
    return Prop("hand", body)


def make_cube(client: int, size: float = CUBE_M) -> Prop:
    """The green cube to deliver; dynamic."""
    body = _compound(client, [{"kind": pb.GEOM_BOX, "rgba": (0.10, 0.75, 0.15, 1.0),
                               "shape": {"halfExtents": [size / 2] * 3}}], mass=0.05, position=(0, 0, -5))
    pb.changeDynamics(body, -1, lateralFriction=1.0, physicsClientId=client)
    return Prop("cube", body, dynamic=True)


def make_person(client: int, floor_z: float, height: float = 1.75) -> Prop:
    """The demonstrator: legs, torso, head and a two-segment arm, as kinematic boxes and cylinders.

    The torso body is the Prop; the arm segments are separate bodies posed by :func:`pose_person`.
    """
    skin = (0.85, 0.70, 0.60, 1.0)
    shirt = (0.20, 0.35, 0.55, 1.0)
    trousers = (0.15, 0.15, 0.20, 1.0)
    leg_len = 0.48 * height
    torso_len = 0.30 * height
    parts = [
        {"kind": pb.GEOM_BOX, "rgba": shirt, "shape": {"halfExtents": [0.12, 0.22, torso_len / 2]}},
        {"kind": pb.GEOM_BOX, "rgba": trousers, "shape": {"halfExtents": [0.10, 0.18, leg_len / 2]},
         "xyz": (0.0, 0.0, -torso_len / 2 - leg_len / 2)},
        {"kind": pb.GEOM_SPHERE, "rgba": skin, "shape": {"radius": 0.11}, "xyz": (0.0, 0.0, torso_len / 2 + 0.14)},
    ]
    torso = _compound(client, parts, mass=0.0, position=(3, 0, floor_z + leg_len + torso_len / 2), collide=False)
    upper = _compound(client, _cylinder_segments(0.045, PERSON_UPPER_ARM_M, shirt), mass=0.0, position=(3, 0, 0),
                      collide=False)
    fore = _compound(client, _cylinder_segments(0.035, PERSON_FOREARM_M, skin), mass=0.0, position=(3, 0, 0),
                     collide=False)
    prop = Prop("person", torso, extra_ids=[upper, fore])
    prop.torso_centre_height = floor_z + leg_len + torso_len / 2  # type: ignore[attr-defined]
    prop.torso_len = torso_len  # type: ignore[attr-defined]
    return prop


PERSON_UPPER_ARM_M = 0.32
PERSON_FOREARM_M = 0.36


def person_arm_pose(hand_world: np.ndarray, standing_xy: Sequence[float], shoulder_height: float,
                    min_x: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(torso centre xy, shoulder, elbow) for a person standing at ``standing_xy`` whose hand is
    at ``hand_world``: the person steps toward the hand (never closer than ``min_x``) and leans
    the shoulder toward it until the arm reaches."""
    reach = PERSON_UPPER_ARM_M + PERSON_FOREARM_M - 0.02
    stand = np.array([max(min_x, float(standing_xy[0])), float(standing_xy[1])])
    shoulder = np.array([stand[0] - 0.05, stand[1] - 0.22, shoulder_height])
    to_hand = hand_world - shoulder
    dist = float(np.linalg.norm(to_hand))
    if dist > reach:  # lean the upper body toward the hand
        shoulder = hand_world - to_hand / dist * reach
        dist = reach
    # Elbow: in the vertical plane through shoulder and hand, dropped below the line.
    a, b = PERSON_UPPER_ARM_M, PERSON_FOREARM_M
    cos_alpha = np.clip((a * a + dist * dist - b * b) / (2 * a * max(dist, 1e-6)), -1.0, 1.0)
    alpha = math.acos(cos_alpha)
    u = (hand_world - shoulder) / max(dist, 1e-6)
    side = np.cross(u, np.array([0.0, 0.0, 1.0]))
    if np.linalg.norm(side) < 1e-6:
        side = np.array([0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    down = np.cross(side, u)
    if down[2] > 0:
        down = -down
    elbow = shoulder + a * (math.cos(alpha) * u + math.sin(alpha) * down)
    torso_xy = shoulder[:2] + np.array([0.05, 0.22])
    return torso_xy, shoulder, elbow


def pose_person(client: int, person: Prop, hand_world: np.ndarray, standing_xy: Sequence[float],
                min_x: float) -> None:
    """Place the demonstrator so that its hand is at ``hand_world`` (m, world)."""
    centre_z = person.torso_centre_height  # type: ignore[attr-defined]
    shoulder_h = centre_z + person.torso_len / 2 - 0.05  # type: ignore[attr-defined]
    torso_xy, shoulder, elbow = person_arm_pose(np.asarray(hand_world, dtype=float), standing_xy, shoulder_h, min_x)
    pb.resetBasePositionAndOrientation(person.body_id, [torso_xy[0], torso_xy[1], centre_z], IDENTITY_QUAT,
                                       physicsClientId=client)
    upper, fore = person.extra_ids
    for body, p0, p1 in ((upper, shoulder, elbow), (fore, elbow, np.asarray(hand_world, dtype=float))):
        pb.resetBasePositionAndOrientation(body, list((p0 + p1) / 2), _quat_z_to(p1 - p0), physicsClientId=client)
