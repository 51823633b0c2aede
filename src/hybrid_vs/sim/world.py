"""The pybullet scene: the workcell URDF with one tool, the props, and the sensors' true mounts.

The true sensor poses (design pose composed with a hidden mount error drawn from the cell's
build seed, config/sim.yaml mount_error.seed) live
here and nowhere else: nothing outside the simulator reads them; calibration estimates them.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np
import pybullet as pb

from hybrid_vs.description import KINECT_NAMES, render_urdf, workcell_urdf
from hybrid_vs.sim import calibration_props
from hybrid_vs.sim import props as props_mod
from hybrid_vs.sim.arm_truth import deviate_joints
from hybrid_vs.transforms import make_transform, matrix_from_quaternion, quaternion_from_matrix, rot_x, rot_y, rot_z

PROP_BUILDERS = {
    "ball": props_mod.make_ball,
    "bullseye": props_mod.make_bullseye,
    "smiley": props_mod.make_smiley_box,
    "pedestal": props_mod.make_pedestal,
    "hand": props_mod.make_hand,
    "cube": props_mod.make_cube,
    "occluder": props_mod.make_occluder,
    "marker": calibration_props.make_marker,
    "aprilgrid": calibration_props.make_aprilgrid,
}
PARKED_POSITION = (0.0, 0.0, -5.0)  # under the floor, out of every view


def small_rigid_error(rng: np.random.Generator, translation_sigma_m: float, rotation_sigma_rad: float) -> np.ndarray:
    """A random 4x4 transform: per-axis Gaussian translation and rotation (rad) errors."""
    rx, ry, rz = rng.normal(0.0, rotation_sigma_rad, 3)
    return make_transform(rot_z(rz) @ rot_y(ry) @ rot_x(rx), rng.normal(0.0, translation_sigma_m, 3))


@dataclass(frozen=True)
class SceneSnapshot:
    """What a renderer needs to reproduce the scene: arm and finger joint positions (rad, m) and
    every prop body's pose (position m, quaternion xyzw)."""

    arm_q: tuple[float, ...]
    finger_q: tuple[float, ...]
    bodies: tuple[tuple[int, tuple[float, ...], tuple[float, ...]], ...]


class SimWorld:
    """The scene in one pybullet client (DIRECT unless ``gui``).

    ``layer`` selects what is drawn: ``all``; ``static`` (only what never moves: table, gantry,
    arm base, Kinect mounts; no props); ``dynamic`` (the rest). Renderers of fixed cameras draw
    the static layer once and composite the dynamic layer over it.
    """

    def __init__(self, tool: str, joint_names: Sequence[str], prop_names: Iterable[str],
                 mount_error: dict, seed: int, physics_dt: float, floor_z: float, person: dict | None,
                 gui: bool = False, layer: str = "all", arm_deviation: Optional[dict] = None) -> None:
        """``arm_deviation``: the arm's hidden joint-origin deviations
        (:func:`hybrid_vs.sim.arm_truth.draw_joint_deviations`); None builds the nominal arm."""
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=self.client)
        pb.setTimeStep(physics_dt, physicsClientId=self.client)
        self.tool = tool
        with tempfile.TemporaryDirectory(prefix="hybrid_vs_urdf_") as tmp:
            path = Path(tmp) / "workcell.urdf"
            xml = workcell_urdf(tool)
            if arm_deviation:
                xml = deviate_joints(xml, arm_deviation)
            path.write_text(render_urdf(xml, layer), encoding="utf-8")
            self.robot = pb.loadURDF(str(path), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                     physicsClientId=self.client)
        self.link_index: dict[str, int] = {}
        self.joint_index: dict[str, int] = {}
        for i in range(pb.getNumJoints(self.robot, physicsClientId=self.client)):
            info = pb.getJointInfo(self.robot, i, physicsClientId=self.client)
            self.joint_index[info[1].decode()] = i
            self.link_index[info[12].decode()] = i
        self.arm_joints = [self.joint_index[n] for n in joint_names]
        self.finger_joints = [self.joint_index[n] for n in ("gripper_left_finger_joint", "gripper_right_finger_joint")
                              if n in self.joint_index]
        for j in self.arm_joints + self.finger_joints:  # kinematic joints: no motor fights resetJointState
            pb.setJointMotorControl2(self.robot, j, pb.VELOCITY_CONTROL, force=0.0, physicsClientId=self.client)
        self.layer = layer
        if layer == "static":
            prop_names, person = (), None
        self.props: dict[str, props_mod.Prop] = {}
        for name in prop_names:
            self.props[name] = PROP_BUILDERS[name](self.client)
        self.person = None
        if person is not None:
            self.person = props_mod.make_person(self.client, floor_z, person["height"])
            self.person_standing = tuple(person["standing"])
            self.person_min_x = float(person["min_x"])
        self.build_seed = int(mount_error["seed"])  # the cell as built, whatever the run's seed
        rng = np.random.default_rng(self.build_seed)
        self._kinect_mount_error = {
            name: small_rigid_error(rng, mount_error["kinect_translation"], mount_error["kinect_rotation"])
            for name in KINECT_NAMES}
        self._stereo_mount_error = small_rigid_error(rng, mount_error["stereo_translation"],
                                                     mount_error["stereo_rotation"])

    def close(self) -> None:
        """Disconnect the pybullet client."""
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    # --- state -------------------------------------------------------------------------------
    def set_arm(self, q: Sequence[float], qd: Sequence[float] | None = None) -> None:
        """Put the arm at joint positions ``q`` (rad) moving at ``qd`` (rad/s)."""
        qd = [0.0] * len(q) if qd is None else qd
        pb.resetJointStatesMultiDof(self.robot, self.arm_joints, targetValues=[[float(x)] for x in q],
                                    targetVelocities=[[float(v)] for v in qd], physicsClientId=self.client)

    def set_fingers(self, positions: Sequence[float]) -> None:
        """Finger joint positions (m from open)."""
        for j, pj in zip(self.finger_joints, positions):
            pb.resetJointState(self.robot, j, float(pj), 0.0, physicsClientId=self.client)

    def finger_positions(self) -> list[float]:
        return [pb.getJointState(self.robot, j, physicsClientId=self.client)[0] for j in self.finger_joints]

    def arm_positions(self) -> np.ndarray:
        return np.array([pb.getJointState(self.robot, j, physicsClientId=self.client)[0] for j in self.arm_joints])

    def place(self, prop: str, position: Sequence[float], quat_xyzw: Sequence[float] = props_mod.IDENTITY_QUAT) -> None:
        """Move a prop (kinematically) to a pose in world."""
        body = self.props[prop].body_id
        pb.resetBasePositionAndOrientation(body, list(position), list(quat_xyzw), physicsClientId=self.client)
        pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    def park(self, prop: str) -> None:
        """Move a prop out of the scene."""
        self.place(prop, PARKED_POSITION)

    def park_person(self) -> None:
        """Move the demonstrator's bodies out of the scene (no-op without a person)."""
        if self.person is not None:
            for body in (self.person.body_id, *self.person.extra_ids):
                pb.resetBasePositionAndOrientation(body, list(PARKED_POSITION), list(props_mod.IDENTITY_QUAT),
                                                   physicsClientId=self.client)

    def pose_person(self, hand_world: Sequence[float], standing_xy: Optional[Sequence[float]] = None) -> None:
        """Have the demonstrator hold its hand at ``hand_world`` (m), standing at ``standing_xy``
        (m, world; default: where they stand, config/sim.yaml person.standing)."""
        if self.person is not None:
            props_mod.pose_person(self.client, self.person, np.asarray(hand_world, dtype=float),
                                  self.person_standing if standing_xy is None else tuple(standing_xy),
                                  self.person_min_x)

    def step_physics(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)

    # --- poses -------------------------------------------------------------------------------
    def link_pose(self, link: str) -> np.ndarray:
        """world_T_link (4x4) of a URDF link, at the current joint state."""
        state = pb.getLinkState(self.robot, self.link_index[link], computeForwardKinematics=True,
                                physicsClientId=self.client)
        return make_transform(matrix_from_quaternion(state[5]), state[4])

    def prop_pose(self, prop: str) -> np.ndarray:
        """world_T_prop (4x4)."""
        pos, orn = pb.getBasePositionAndOrientation(self.props[prop].body_id, physicsClientId=self.client)
        return make_transform(matrix_from_quaternion(orn), pos)

    def kinect_pose(self, name: str) -> np.ndarray:
        """The true world_T_optical of a Kinect (design pose with its hidden mount error)."""
        return self.link_pose(f"{name}_nominal_optical_frame") @ self._kinect_mount_error[name]

    def stereo_pose(self) -> np.ndarray:
        """The true world_T_optical of the wrist stereo sensor at the current joint state."""
        return self.link_pose("stereo_nominal_optical_frame") @ self._stereo_mount_error

    # --- rendering support -------------------------------------------------------------------
    def snapshot(self) -> SceneSnapshot:
        """The scene's moving state, for a render worker to reproduce."""
        bodies = []
        ids = [p.body_id for p in self.props.values()]
        if self.person is not None:
            ids += [self.person.body_id, *self.person.extra_ids]
        for body in ids:
            pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
            bodies.append((body, tuple(pos), tuple(orn)))
        return SceneSnapshot(tuple(self.arm_positions()), tuple(self.finger_positions()), tuple(bodies))

    def apply_snapshot(self, snap: SceneSnapshot) -> None:
        """Reproduce a snapshot taken from an identically built world."""
        self.set_arm(snap.arm_q)
        self.set_fingers(snap.finger_q)
        for body, pos, orn in snap.bodies:
            pb.resetBasePositionAndOrientation(body, list(pos), list(orn), physicsClientId=self.client)

    def glossy_body_ids(self) -> list[int]:
        return [p.body_id for p in self.props.values() if p.glossy]


def quat_of(rotation: np.ndarray) -> tuple[float, ...]:
    """Quaternion (x, y, z, w) of a 3x3 rotation, as pybullet takes it."""
    return tuple(float(v) for v in quaternion_from_matrix(rotation))

