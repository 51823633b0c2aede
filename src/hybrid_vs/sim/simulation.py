"""The simulated workcell as one object that advances in fixed physics steps of simulated time.

It owns the pybullet world, the arm's controllers, the demonstrator and the sensor schedule, and
says what is due at each step (joint states, camera frames, ground truth). The ROS bridge
(scripts/pybullet_bridge) turns that into topics; the in-process runner uses it directly.

A frame captured at time t is handed out at t + latency: rendering happens meanwhile, in worker
processes, so the simulated timing does not depend on the CPU.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence

import numpy as np

from hybrid_vs.arm.trajectory import ArmLimits, Trajectory
from hybrid_vs.calibration.tcp import apply_tcp
from hybrid_vs.config import ConfigError, as_float, as_vector, load_config, reject_unknown
from hybrid_vs.description import KINECT_NAMES, workcell_urdf
from hybrid_vs.factory_kinematics import apply_factory_kinematics
from hybrid_vs.kinematics import IKSolver, URModel, load_ur_model
from hybrid_vs.sim import camera_models as cm
from hybrid_vs.sim import props as props_mod
from hybrid_vs.sim.arm_controller import ArmController
from hybrid_vs.sim.arm_truth import ArmResponse, deviate_joints, draw_joint_deviations, factory_origins, quantise_joints
from hybrid_vs.sim.demonstrator import Demonstrator, GatedDemonstrator, HandTremor, demonstrator_from_config
from hybrid_vs.sim.errors import active_errors, stream_rng, validate_errors
from hybrid_vs.sim.rendering import RENDERERS, CameraSpec, Frame, RenderPool, WorldSpec, stereo_params
from hybrid_vs.sim.world import PARKED_POSITION, SimWorld, quat_of
from hybrid_vs.transforms import invert, make_transform, rot_z, transform_points
from hybrid_vs.urdf_chain import UrdfModel

SIM_KEYS = {"physics_dt", "joint_state_rate", "truth_rate", "velocity_timeout", "real_time_factor",
            "render_workers", "renderer", "clock_rate", "seed", "kinect", "stereo", "mount_error", "person",
            "world", "errors", "lockstep"}
CAMERA_KEYS = {"rate", "latency", "width", "height", "fx", "fy", "hfov", "near", "far", "color_noise_sigma", "noise",
               "baseline_error", "camera_info_d"}
MAX_TARGET_SPEED_MPS = 3.0  # a target "faster" than this between two steps was set there (a new trial)
STEREO_BASELINE_STREAM = 99  # random stream (with the seed) of the hidden stereo baseline error
# How the demonstrator's hand holds each target: hand position relative to the target (m, world).
HOLD_OFFSET = {"ball": (0.07, 0.0, -0.01), "hand": (0.10, 0.0, -0.02)}


@dataclass
class JointStateSample:
    """Arm (and finger) joint state at ``stamp`` (s): names, positions (rad | m), velocities."""

    stamp: float
    names: list[str]
    positions: np.ndarray
    velocities: np.ndarray


@dataclass
class TruthSample:
    """Ground truth of the current target at ``stamp``: world_T_target (4x4) and the tip."""

    stamp: float
    target: str
    world_T_target: np.ndarray
    world_T_tip: np.ndarray


@dataclass
class StepOutput:
    """What became due during one step."""

    joint_state: Optional[JointStateSample] = None
    truth: Optional[TruthSample] = None
    frames: list[Frame] = field(default_factory=list)


@dataclass
class _Schedule:
    period: float
    next_time: float

    def due(self, now: float) -> bool:
        if now + 1e-9 >= self.next_time:
            self.next_time += self.period
            return True
        return False


def camera_specs(sim_cfg: dict) -> list[CameraSpec]:
    """The four Kinects and the stereo sensor as configured (intrinsics as camera_info gives them)."""
    specs = []
    errors = active_errors(sim_cfg)
    k = sim_cfg["kinect"]
    intr = cm.PinholeIntrinsics(width=int(k["width"]), height=int(k["height"]), fx=float(k["fx"]), fy=float(k["fy"]),
                                cx=(int(k["width"]) - 1) / 2.0, cy=(int(k["height"]) - 1) / 2.0)
    build_seed = int(sim_cfg["mount_error"]["seed"])
    for i, name in enumerate(KINECT_NAMES):
        true_intr = None
        if "kinect_intrinsics" in errors:   # the camera as made, against its factory camera_info
            e = errors["kinect_intrinsics"]
            rng = stream_rng(build_seed, "kinect_intrinsics", i)
            fx, fy = intr.fx * (1.0 + rng.normal(0.0, e["focal_sigma_rel"], 2))
            cx, cy = np.array([intr.cx, intr.cy]) + rng.normal(0.0, e["principal_sigma_px"], 2)
            true_intr = cm.PinholeIntrinsics(intr.width, intr.height, float(fx), float(fy), float(cx), float(cy))
        specs.append(CameraSpec(name, "kinect", i, intr, float(k["near"]), float(k["far"]),
                                float(k["color_noise_sigma"]), dict(k.get("noise") or {}), errors, true_intr))
    s = sim_cfg["stereo"]
    intr_s = cm.PinholeIntrinsics.from_fov(int(s["width"]), int(s["height"]), float(s["hfov"]))
    specs.append(CameraSpec("stereo", "stereo", len(KINECT_NAMES), intr_s, float(s["near"]), float(s["far"]),
                            float(s["color_noise_sigma"]), dict(s.get("noise") or {}), errors))
    return specs


def validate_sim_config(sim_cfg: dict) -> dict:
    """Check config/sim.yaml's structure and ranges; ConfigError names the bad key and value."""
    reject_unknown(sim_cfg, SIM_KEYS, "sim")
    as_float(sim_cfg["physics_dt"], "sim.physics_dt", 1e-4, 0.05)
    for key in ("joint_state_rate", "truth_rate", "clock_rate"):
        as_float(sim_cfg[key], f"sim.{key}", 1.0, 1000.0)
    as_float(sim_cfg["velocity_timeout"], "sim.velocity_timeout", 0.0, 10.0)
    as_float(sim_cfg["real_time_factor"], "sim.real_time_factor", 0.0, 100.0)
    as_float(sim_cfg["render_workers"], "sim.render_workers", 0, 16)
    lockstep = sim_cfg.get("lockstep", {})
    if not isinstance(lockstep, dict):
        raise ConfigError(f"sim.lockstep: expected a mapping (enabled, timeout_s, processing_s), got {lockstep!r}")
    reject_unknown(lockstep, {"enabled", "timeout_s", "processing_s"}, "sim.lockstep")
    if not isinstance(lockstep.get("enabled", False), bool):
        raise ConfigError(f"sim.lockstep.enabled: expected true or false, got {lockstep['enabled']!r}")
    as_float(lockstep.get("timeout_s", 1.0), "sim.lockstep.timeout_s", 0.01, 60.0)
    as_float(lockstep.get("processing_s", 0.0), "sim.lockstep.processing_s", 0.0, 1.0)
    validate_errors(sim_cfg.get("world", "paper"), sim_cfg.get("errors"))
    if sim_cfg.get("renderer", "gl") not in RENDERERS:
        raise ConfigError(f"sim.renderer: {sim_cfg['renderer']!r} is not one of {', '.join(RENDERERS)}")
    for cam in ("kinect", "stereo"):
        reject_unknown(sim_cfg[cam], CAMERA_KEYS, f"sim.{cam}")
        as_float(sim_cfg[cam]["rate"], f"sim.{cam}.rate", 0.1, 60.0)
        as_float(sim_cfg[cam]["latency"], f"sim.{cam}.latency", 0.0, 1.0)
        if "camera_info_d" in sim_cfg[cam]:
            as_vector(sim_cfg[cam]["camera_info_d"], f"sim.{cam}.camera_info_d", 5)
    return sim_cfg


def factory_kinematics(sim_cfg: Optional[dict] = None, ur_model: Optional[URModel] = None) -> dict:
    """The simulated arm's factory calibration, as ur_calibration extracts it from a real UR:
    ``{joint: (x, y, z, roll, pitch, yaw)}`` (m, rad), the joint origins of the arm as built
    (``mount_error.seed``'s hidden deviations; the nominal ones where arm_kinematics is off)."""
    cfg = validate_sim_config(dict(sim_cfg if sim_cfg is not None else load_config("sim")))
    ur = ur_model or load_ur_model()
    errors = active_errors(cfg)
    deviation = {}
    if "arm_kinematics" in errors:
        deviation = draw_joint_deviations(int(cfg["mount_error"]["seed"]), ur.joint_names, errors["arm_kinematics"])
    return factory_origins(workcell_urdf("touch"), deviation, ur.joint_names)


class Simulation:
    """The workcell in simulated time. Create it, then call :meth:`step` repeatedly."""

    def __init__(self, scenario: str, tcp_speed_limit: float, seed: Optional[int] = None,
                 sim_cfg: Optional[dict] = None, waypoints: Optional[Sequence[Sequence[float]]] = None,
                 render_workers: Optional[int] = None, enable_cameras: bool = True, gui: bool = False,
                 ur_model: Optional[URModel] = None, extra_props: Sequence[str] = (),
                 kinematics: Optional[Mapping[str, Sequence[float]]] = None,
                 tool: Optional[str] = None, tcp: Optional[Sequence[float]] = None) -> None:
        """``extra_props``: props beyond the scenario's (parked until used, e.g. a fault's occluder).
        ``kinematics``: the arm's joint origins from its factory calibration
        (:func:`factory_kinematics`, or a ur_calibration file's), which the planner's model then
        uses in place of the nominal ones (None: the nominal model). ``tool``: the tool mounted
        (None: the scenario's). ``tcp``: that tool's tip in tool0 (m) as calibration measured it
        (hybrid_vs.calibration.tcp), which the planner's model takes in place of the design tip
        (None: the design tip); the tool as built stays the design one."""
        self.sim_cfg = validate_sim_config(dict(sim_cfg if sim_cfg is not None else load_config("sim")))
        cell = load_config("workcell")
        scen_all = load_config("scenarios")
        if scenario not in scen_all["scenarios"]:
            raise ConfigError(f"scenario: {scenario!r} is not one of {', '.join(scen_all['scenarios'])}")
        self.scenario_name = scenario
        self.scenario = scen_all["scenarios"][scenario]
        self.seed = int(self.sim_cfg["seed"] if seed is None else seed)
        self.ur = ur_model or load_ur_model()
        self.dt = float(self.sim_cfg["physics_dt"])
        self.tool = tool if tool is not None else self.scenario["tool"]
        self.target = self.scenario["target"]
        self.errors = active_errors(self.sim_cfg)
        build_seed = int(self.sim_cfg["mount_error"]["seed"])
        # what the planner knows (nominal, or the factory calibration it was given), and the arm
        # as built (with its hidden deviations)
        self.kinematics = None if kinematics is None else {k: tuple(float(x) for x in v)
                                                           for k, v in kinematics.items()}
        self.tcp = None if tcp is None else np.asarray(tcp, dtype=float).reshape(3).copy()
        self.urdf = UrdfModel.from_string(self.model_urdf(self.tool))
        self.tip_solver = self.model_solver("tip")
        arm_deviation = None
        # the arm as built: the nominal one unless it has deviations (whatever the planner was given)
        self._true_tip_solver = (self.tip_solver if self.kinematics is None and self.tcp is None else
                                 IKSolver(UrdfModel.from_string(workcell_urdf(self.tool)), "world", "tip"))
        if "arm_kinematics" in self.errors:
            arm_deviation = draw_joint_deviations(build_seed, self.ur.joint_names, self.errors["arm_kinematics"])
            true_urdf = UrdfModel.from_string(deviate_joints(workcell_urdf(self.tool), arm_deviation))
            # forward kinematics only: the arm as built is not the DH table
            self._true_tip_solver = IKSolver(true_urdf, "world", "tip", consistency_tolerance=float("inf"))
        prop_names = list(self.scenario["props"]) + [p for p in extra_props if p not in self.scenario["props"]]
        world_kwargs = dict(tool=self.tool, joint_names=list(self.ur.joint_names), prop_names=prop_names,
                            mount_error=self.sim_cfg["mount_error"], seed=self.seed, physics_dt=self.dt,
                            floor_z=-float(cell["table"]["height"]), person=self.sim_cfg.get("person"), gui=gui,
                            arm_deviation=arm_deviation)
        self.world = SimWorld(**world_kwargs)
        self.limits = ArmLimits.from_config(tcp_speed_limit, self.ur, cell["bounds"])
        home_q = np.asarray(self.scenario.get("home_q", scen_all["defaults"]["home_q"]), dtype=float)
        self.home_q = home_q.copy()     # rad: where the arm starts (and the stage's way round)
        self.controller = ArmController(self.limits, self.tip_position, home_q,
                                        velocity_timeout_s=float(self.sim_cfg["velocity_timeout"]),
                                        tips_of=self.tip_positions)
        if not self.limits.within_bounds(self.tip_position(home_q)):
            tip = self.tip_position(home_q).round(3).tolist()
            raise ConfigError(f"home_q puts the tip at {tip}, outside the bounds")
        self.world.set_arm(home_q)
        response = self.errors.get("arm_response")
        self.response = None if response is None else ArmResponse(home_q, self.dt, response["latency_s"],
                                                                   response["lag_s"])
        self.q = home_q.copy()          # the joints as they are (the controller holds the reference)
        self.qd = np.zeros_like(home_q)
        self._joint_resolution = self.errors.get("joint_state_noise", {}).get("resolution_rad", 0.0)
        self.demonstrator: Demonstrator = demonstrator_from_config(self.scenario["demonstrator"], waypoints)
        tremor = self.errors.get("hand_tremor")
        self.tremor = None if tremor is None else HandTremor.from_params(tremor, stream_rng(self.seed, "hand_tremor"))
        self.ball_yields = "ball_yields" in self.errors
        self._push = np.zeros(3)        # how far the tip has pushed the held ball since reset_push (m, world)
        self._held_off = np.zeros(3)    # where the hand holds the ball off its path: earlier pushes (m, world)
        self.push_m = 0.0               # the largest push (or penetration, if it does not yield) since reset_push
        timing = self.errors.get("camera_timing", {})
        self._timing_rng = stream_rng(self.seed, "camera_timing")
        self._stamp_jitter = {"kinect": timing.get("kinect_stamp_jitter_s", 0.0),
                              "stereo": timing.get("stereo_stamp_jitter_s", 0.0)}
        self._delivery_jitter = timing.get("delivery_jitter_s", 0.0)
        self._etoh_clock_offset = self.errors.get("clock_offset", {}).get("etoh_offset_s", 0.0)
        self.time = 0.0
        self._joint_sched = _Schedule(1.0 / float(self.sim_cfg["joint_state_rate"]), 0.0)
        self._truth_sched = _Schedule(1.0 / float(self.sim_cfg["truth_rate"]), 0.0)
        self.cameras = camera_specs(self.sim_cfg) if enable_cameras else []
        self._cam_sched: dict[str, _Schedule] = {}
        self._latency: dict[str, float] = {}
        for spec in self.cameras:
            section = self.sim_cfg[spec.kind]
            period = 1.0 / float(section["rate"])
            # Stagger the Kinects across their period so that their renders spread out.
            phase = period * spec.index / len(KINECT_NAMES) if spec.kind == "kinect" else 0.0
            self._cam_sched[spec.name] = _Schedule(period, phase)
            self._latency[spec.name] = float(section["latency"])
        self._in_flight: list[tuple[float, int, float]] = []  # (due time, ticket, stamp error)
        self._target_was: Optional[np.ndarray] = None       # the target's position a step ago (m)
        self._colour_sees_motion = bool({"color_depth_offset", "motion_blur", "stereo_motion_blur"} & set(self.errors))
        self._stereo_moves = "stereo_motion_blur" in self.errors   # the wrist camera's own motion blurs it
        self._stereo_was: Optional[np.ndarray] = None       # the stereo's world pose a step ago
        self._stereo_meta: Optional[cm.StereoDisparityModel] = None
        self._target_position: Optional[np.ndarray] = None
        self._person_for: Optional[np.ndarray] = None  # target position the person was posed for
        self._held: Optional[tuple[str, np.ndarray]] = None  # (prop, tip_T_prop) in the gripper
        self.target_hidden_until = -np.inf  # sim s: a held target is out of the cell until then
        # Where the target is: on the tool tip (tracking_etoh), at a fixed pose, or held.
        self.target_on_tip = bool(self.scenario.get("target_on_tip", False))
        self.tip_offset = np.asarray(self.scenario.get("tip_offset", [0.0, 0.0, 0.0]), dtype=float)
        fixed = self.scenario.get("target_pose")
        self.fixed_target_pose = None if fixed is None else make_transform(
            rot_z(float(fixed.get("yaw", 0.0))), np.asarray(fixed["xyz"], dtype=float))
        person = self.sim_cfg.get("person") or {}
        stand = person.get("standing", [1.15, 0.0])
        self._standing = (float(stand[0]), float(stand[1]))
        self._rest_hand = np.array([stand[0] - 0.1, stand[1] - 0.3, 0.2])  # the arm hanging down
        workers = int(self.sim_cfg["render_workers"] if render_workers is None else render_workers)
        self.world_spec = WorldSpec({**world_kwargs, "gui": False})  # what builds this world again
        self.pool = RenderPool(self.world_spec, self.cameras, self.seed, workers,
                               inline_world=self.world, renderer=str(self.sim_cfg.get("renderer", "gl"))
                               ) if self.cameras else None
        self._place_target()

    def model_urdf(self, tool: str) -> str:
        """The workcell URDF with ``tool`` as the planner knows it: nominal, or with the factory
        calibration's joint origins (``kinematics``), and the mounted tool's tip where calibration
        measured it (``tcp``)."""
        xml = workcell_urdf(tool)
        xml = xml if self.kinematics is None else apply_factory_kinematics(xml, self.kinematics)
        return apply_tcp(xml, self.tcp) if tool == self.tool else xml

    def model_solver(self, link: str, tool: Optional[str] = None) -> IKSolver:
        """IK/FK from world to ``link`` on the planner's model of the arm (see :meth:`model_urdf`)."""
        urdf = self.urdf if tool is None or tool == self.tool else UrdfModel.from_string(self.model_urdf(tool))
        return IKSolver(urdf, "world", link, calibrated=self.kinematics is not None)

    def stereo_model(self) -> "cm.StereoDisparityModel":
        """The stereo sensor as its driver describes it (the DisparityImage fields f, T and the
        disparity range). Its baseline is the factory value, which differs from the simulated
        sensor's true baseline by a hidden error (sim.yaml stereo.baseline_error): a depth scale
        error of the same size, which no extrinsic calibration removes."""
        if self._stereo_meta is None:
            spec = next(c for c in self.cameras if c.kind == "stereo")
            true = stereo_params(spec)
            sigma = float(self.sim_cfg["stereo"].get("baseline_error", 0.0))
            build_seed = int(self.sim_cfg["mount_error"]["seed"])
            error = float(np.random.default_rng([build_seed, STEREO_BASELINE_STREAM]).normal(0.0, sigma))
            believed = dataclasses.replace(true, baseline_m=true.baseline_m * (1.0 + error))
            self._stereo_meta = cm.StereoDisparityModel(believed, np.random.default_rng(0))
        return self._stereo_meta

    # --- kinematics ---------------------------------------------------------------------------
    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip position (m, world) at joint positions q (rad), by the nominal kinematics (what
        the planner and the controller's checks use)."""
        return self.tip_solver.fk(q)[:3, 3]

    def tip_positions(self, qs: np.ndarray) -> np.ndarray:
        """Tip positions (N, 3) m, world, at joint positions ``qs`` (N, 6) rad, by the nominal
        kinematics in one pass."""
        return self.tip_solver.fk_batch(qs)[:, :3, 3]

    def true_tip_position(self) -> np.ndarray:
        """Where the tip really is now (m, world): the arm as built, at its actual joints."""
        return self._true_tip_solver.fk(self.q)[:3, 3]

    def teleport_arm(self, q: Sequence[float]) -> None:
        """Set the arm at rest at ``q`` (rad) at once, the controller's reference with it (a
        scripted reset, not a motion)."""
        q = np.asarray(q, dtype=float)
        self.controller.stop()
        self.controller.q = q.copy()
        self.controller.qd = np.zeros_like(q)
        if self.response is not None:
            self.response.reset(q)
        self.q, self.qd = q.copy(), np.zeros_like(q)
        self.world.set_arm(q)

    def reset_push(self) -> None:
        """Start measuring how far the tip pushes the held ball from now on (a new trial: the
        demonstrator holds it afresh, where it is: a ball the tip had pushed aside stays there)."""
        self._held_off = self._held_off + self._push
        self._push = np.zeros(3)
        self.push_m = 0.0

    def carry_target(self, index: int) -> bool:
        """The demonstrator carries the target from where it is to waypoint ``index`` (a
        GatedDemonstrator's :meth:`~hybrid_vs.sim.demonstrator.GatedDemonstrator.release`); what
        the tip had pushed the held ball aside is carried out along the way."""
        if not isinstance(self.demonstrator, GatedDemonstrator):
            raise TypeError(f"carry_target: the demonstrator is a {type(self.demonstrator).__name__}, not gated")
        offset = self._held_off + self._push
        self._held_off, self._push = np.zeros(3), np.zeros(3)
        return self.demonstrator.release(self.time, index, from_offset=offset)

    # --- commands -----------------------------------------------------------------------------
    def command_trajectory(self, traj: Trajectory) -> None:
        """Execute ``traj`` from now on (CommandRefused if it breaks a limit; nothing changes then)."""
        self.controller.command_trajectory(traj, self.time)

    def command_velocity(self, velocities: Sequence[float]) -> None:
        """Joint velocities (rad/s) from now on, until the timeout (CommandRefused if unsafe)."""
        self.controller.command_velocity(velocities, self.time)

    @property
    def refusals(self) -> dict:
        return dict(self.controller.refusals)

    def note_refusal(self, kind: str) -> None:
        """Count a command refused before it reached the controller (malformed message)."""
        self.controller.refusals[kind] = self.controller.refusals.get(kind, 0) + 1

    def set_gripper(self, closing_m: float) -> None:
        """Both fingers' travel from open (m, 0 = open)."""
        self.world.set_fingers([closing_m, closing_m])

    def grasp(self, prop: str) -> None:
        """Hold ``prop`` in the gripper from now on: it moves with the tip, as a closed gripper
        carries it (a kinematic attachment, not friction)."""
        world_T_tip = self.world.link_pose("tip")
        self._held = (prop, invert(world_T_tip) @ self.world.prop_pose(prop))

    def release(self) -> None:
        """Let go of the held prop; physics takes it from here."""
        self._held = None

    def place_fixed_target(self, world_T_target: np.ndarray) -> None:
        """Move a fixed target (a scenario with ``target_pose``) to a new pose (4x4, world) at
        the next step."""
        if self.fixed_target_pose is None:
            raise ConfigError(f"scenario {self.scenario_name!r} has no fixed target to move")
        self.fixed_target_pose = np.asarray(world_T_target, dtype=float).copy()
        self._target_position = None

    # --- stepping -----------------------------------------------------------------------------
    def _place_target(self, pose_person: bool = True) -> None:
        """Move the target as the scenario says: on the tool tip, at a fixed pose, or in the
        demonstrator's hand (and the demonstrator's body with it)."""
        if self.target_on_tip:
            world_T_tip = self._true_tip_solver.fk(self.q)
            self.world.place(self.target, transform_points(world_T_tip, [self.tip_offset])[0],
                             quat_of(world_T_tip[:3, :3]))
            if pose_person and self._person_for is None:
                self._person_for = self._rest_hand
                self.world.pose_person(self._rest_hand)
            return
        if self.fixed_target_pose is not None:
            if self._target_position is None:
                self._target_position = self.fixed_target_pose[:3, 3]
                self.world.place(self.target, self._target_position, quat_of(self.fixed_target_pose[:3, :3]))
            if pose_person:
                hand, standing = self.idle_pose(self.time)
                key = np.concatenate([hand, standing])
                if not np.array_equal(key, self._person_for):
                    self._person_for = key
                    self.world.pose_person(hand, standing)
            return
        position = self.demonstrator.position(self.time)
        if self.time < self.target_hidden_until:  # the demonstrator took it out of the cell
            position = np.asarray(PARKED_POSITION, dtype=float)
        if self.tremor is not None and self.time >= self.target_hidden_until:
            position = position + self.tremor.offset(self.time)
        position = position + self._held_off + self._push
        if self._target_position is None or not np.array_equal(position, self._target_position):
            self._target_position = position
            self.world.place(self.target, position)
        offset = HOLD_OFFSET.get(self.target)
        hidden = self.time < self.target_hidden_until    # the person keeps where they went
        if offset is not None and pose_person and not hidden and not np.array_equal(position, self._person_for):
            self._person_for = position
            self.world.pose_person(position + np.asarray(offset))

    def idle_pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(hand (m, world), where the person stands (x, y)) at time t (s) while nobody holds the
        target: :meth:`idle_hand`, and with the ``person_walks`` error source, every
        ``period_s`` a walk along the table (``lane_x_m``) out to ``reach_y_m`` and back,
        alternating sides, the hand hanging at the side."""
        walk = self.errors.get("person_walks")
        stand = np.asarray(self._standing, dtype=float)
        if walk is not None and t >= walk["first_s"]:
            k, phase = divmod(t - walk["first_s"], walk["period_s"])
            duration = 2.0 * walk["reach_y_m"] / walk["speed_mps"] * (np.pi / 2.0)   # peak speed = speed_mps
            if phase < duration:
                side = 1.0 if int(k) % 2 == 0 else -1.0
                y = side * walk["reach_y_m"] * np.sin(np.pi * phase / duration)
                walker = np.array([walk["lane_x_m"], stand[1] + y])
                return self._rest_hand + np.append(walker - stand, 0.0), walker
        return self.idle_hand(t), stand

    def idle_hand(self, t: float) -> np.ndarray:
        """Where the person's hand is at time t (s) while nobody holds the target (a fixed
        target): hanging at rest, and every ``idle.period_s`` reaching toward the target for
        ``idle.reach_s`` (to ``idle.reach_offset`` from it, m, world), as a person who shares the
        cell points or leans in; the arm and body then occlude some views of the target."""
        idle = (self.sim_cfg.get("person") or {}).get("idle")
        if not idle or self._target_position is None:
            return self._rest_hand
        period, reach = float(idle["period_s"]), float(idle["reach_s"])
        phase = (t - float(idle.get("first_s", 0.0))) % period
        if t < float(idle.get("first_s", 0.0)) or phase >= reach:
            return self._rest_hand
        s = np.sin(np.pi * phase / reach) ** 2  # out and back, smoothly
        toward = self._target_position + np.asarray(idle["reach_offset"], dtype=float)
        return self._rest_hand + s * (toward - self._rest_hand)

    def step(self) -> StepOutput:
        """Advance by one physics step; returns what became due at the new time."""
        self.time = round(self.time + self.dt, 9)
        q, qd = self.controller.step(self.time, self.dt)
        if self.response is not None:
            q, qd = self.response.step(q)
        self.q, self.qd = q, qd
        self.world.set_arm(q, qd)
        if self.target == "ball" and not self.target_on_tip:
            self._ball_contact()
        # The person's body only matters to the cameras: pose it at the truth rate, not every step.
        self._place_target(pose_person=self._truth_sched.next_time <= self.time + 1e-9)
        if self._held is not None:
            prop, tip_T_prop = self._held
            world_T_prop = self.world.link_pose("tip") @ tip_T_prop
            self.world.place(prop, world_T_prop[:3, 3], quat_of(world_T_prop[:3, :3]))
        self.world.step_physics()
        self.world.set_arm(q, qd)  # the arm is position-controlled: no sag under gravity in the step
        out = StepOutput()
        if self._joint_sched.due(self.time):
            out.joint_state = JointStateSample(self.time, list(self.ur.joint_names),
                                               quantise_joints(q, self._joint_resolution), qd.copy())
        if self._truth_sched.due(self.time):
            out.truth = TruthSample(self.time, self.target, self.world.prop_pose(self.target),
                                    self.world.link_pose("tip"))
        if self.pool is not None:
            snapshot = None
            motion: tuple = ()
            if self._colour_sees_motion:   # only the colour capture's offset and blur need it
                target_now = self.world.prop_pose(self.target)[:3, 3]
                velocity = (np.zeros(3) if self._target_was is None else (target_now - self._target_was) / self.dt)
                if float(np.linalg.norm(velocity)) > MAX_TARGET_SPEED_MPS:   # set somewhere else, not moved there
                    velocity = np.zeros(3)
                self._target_was = target_now
                motion = ((self.world.props[self.target].body_id, target_now, velocity),)
            stereo_velocity, stereo_now = None, None
            if self._stereo_moves:
                stereo_now = self.world.stereo_pose()
                stereo_velocity = (None if self._stereo_was is None
                                   else pose_velocity(self._stereo_was, stereo_now, self.dt))
                if stereo_velocity is not None and float(np.linalg.norm(stereo_velocity[0])) > MAX_TARGET_SPEED_MPS:
                    stereo_velocity = None          # the arm was set there (a reset), not moved
                self._stereo_was = stereo_now
            for spec in self.cameras:
                if self._cam_sched[spec.name].due(self.time):
                    snapshot = snapshot or self.world.snapshot()
                    if spec.kind == "stereo":
                        pose = stereo_now if stereo_now is not None else self.world.stereo_pose()
                    else:
                        pose = self.world.kinect_pose(spec.name)
                    ticket = self.pool.submit(spec.name, pose, snapshot, self.time, motion,
                                              stereo_velocity if spec.kind == "stereo" else None)
                    due = self.time + self._latency[spec.name]
                    stamp_error = 0.0
                    if self._delivery_jitter > 0.0:
                        due += float(self._timing_rng.uniform(0.0, self._delivery_jitter))
                    if self._stamp_jitter[spec.kind] > 0.0:
                        stamp_error = float(self._timing_rng.normal(0.0, self._stamp_jitter[spec.kind]))
                    if spec.kind == "kinect":
                        stamp_error += self._etoh_clock_offset
                    self._in_flight.append((due, ticket, stamp_error))
            still = []
            for due, ticket, stamp_error in self._in_flight:
                if self.time + 1e-9 >= due:
                    frame = self.pool.result(ticket)
                    # the stamp its driver gives it (capture time, off by the stamp's error)
                    frame.capture_time = round(frame.capture_time + stamp_error, 9)
                    out.frames.append(frame)
                else:
                    still.append((due, ticket, stamp_error))
            self._in_flight = still
        return out

    def _ball_contact(self) -> None:
        """The tip against the held ball: a ball that yields moves out of the tip's way (its
        displacement is the push); one that does not is penetrated (the depth is the push)."""
        if self._target_position is None:
            return
        centre = self._target_position
        tip = self._true_tip_solver.fk(self.q)[:3, 3]
        away = centre - tip
        dist = float(np.linalg.norm(away))
        depth = props_mod.BALL_RADIUS_M - dist
        if depth <= 0.0 or dist < 1e-9:
            return
        if self.ball_yields:
            self._push = self._push + depth * away / dist
            self._target_position = centre + depth * away / dist
            self.world.place(self.target, self._target_position)
            self.push_m = max(self.push_m, float(np.linalg.norm(self._push)))
        else:
            self.push_m = max(self.push_m, depth)

    def close(self) -> None:
        """Stop the render workers and disconnect pybullet."""
        if self.pool is not None:
            self.pool.close()
            self.pool = None
        self.world.close()


def pose_velocity(world_T_was: np.ndarray, world_T_now: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(linear m/s, angular rad/s), both in the world, of a frame that moved from ``world_T_was``
    to ``world_T_now`` (4x4) in ``dt`` s (first order in the rotation: one physics step)."""
    linear = (world_T_now[:3, 3] - world_T_was[:3, 3]) / dt
    d = world_T_now[:3, :3] @ world_T_was[:3, :3].T
    angular = 0.5 * np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / dt
    return linear, angular

