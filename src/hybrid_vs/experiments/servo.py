"""The servo loop in-process: the simulator's frames through the perception pipeline, the
Master's switching and the segment scheduler, back to the simulated arm. These are the cores
that the ROS nodes run, at the rates of config/master.yaml and config/replanner.yaml, on sim
time.

With ``controller="hybrid"`` (config/velocity_servo.yaml) the final approach is the velocity
servo's (:mod:`hybrid_vs.planning.handover`): at every joint state it aims at the Master's
target as predicted for now (:mod:`hybrid_vs.perception.prediction`) and commands the velocity
controller, switching the arm's controllers as the driver's controller manager does.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional

import numpy as np

from hybrid_vs.arm.controllers import STRICT
from hybrid_vs.arm.trajectory import CommandRefused
from hybrid_vs.config import load_config
from hybrid_vs.description import KINECT_NAMES
from hybrid_vs.experiments.pipeline import Estimate, PerceptionPipeline
from hybrid_vs.master import EINH, Decision, MasterParams, MasterStateMachine, Sighting, select_etoh_cameras
from hybrid_vs.perception.prediction import ConstantVelocityFilter
from hybrid_vs.perception.trackers import Frustum
from hybrid_vs.planning.handover import ARM_CONTROLLER, SEGMENTED, VELOCITY, Handover, load_continuous_config
from hybrid_vs.planning.hold import ServoInputs
from hybrid_vs.planning.replanner import ReplannerConfig, Segment, SegmentPlanner, SegmentScheduler, servo_tick
from hybrid_vs.planning.velocity import VelocityCommand, VelocityServo
from hybrid_vs.sim.simulation import Simulation, StepOutput

if TYPE_CHECKING:
    from hybrid_vs.experiments.faults import Fault


def master_params(mode: str, spec: Optional[dict] = None) -> tuple[MasterParams, float]:
    """The Master's switching parameters for ``mode`` and its rate (Hz), from config/master.yaml."""
    spec = load_config("master") if spec is None else spec
    params = MasterParams.from_dict({**spec.get("switching", {}), "mode": mode}, "master.switching")
    return params, float(spec.get("rate_hz", 30.0))


def replanner_config(target: str, spec: Optional[dict] = None) -> ReplannerConfig:
    """The replanner's configuration for a scenario's target, from config/replanner.yaml."""
    return ReplannerConfig.from_dict(load_config("replanner") if spec is None else spec, target)


@dataclass
class ServoStep:
    """One simulator step of the loop: its output, the Master's decision if it decided at this
    step (None otherwise; ServoLoop.decision keeps the latest), the segment sent at this step
    (if any) and the new estimates."""

    out: StepOutput
    decision: Optional[Decision]
    sent: Optional[Segment]
    estimates: list


class ServoLoop:
    """Perception -> Master -> replanner -> arm, in-process. Call :meth:`step` repeatedly."""

    def __init__(self, sim: Simulation, mode: str = "hybrid", pipeline: Optional[PerceptionPipeline] = None,
                 fault: Optional["Fault"] = None, controller: Optional[str] = None) -> None:
        """``fault`` (hybrid_vs.experiments.faults) acts on the world and the frames, if given;
        ``controller``: 'segmented' or 'hybrid' (None: config/velocity_servo.yaml's)."""
        self.sim = sim
        self.fault = fault
        self.pipeline = pipeline or PerceptionPipeline(sim)
        params, master_rate = master_params(mode)
        self.master = MasterStateMachine(params)
        self.config = replanner_config(sim.scenario.get("goal", sim.target))
        self.scheduler = SegmentScheduler(SegmentPlanner(sim.tip_solver, sim.limits, self.config))
        stereo_cfg = load_config("workcell")["stereo"]
        spec = next(c for c in sim.cameras if c.kind == "stereo")
        self.frustum = Frustum.from_intrinsics(spec.intrinsics, *stereo_cfg["range"])
        self.master_period = 1.0 / master_rate
        self.replanner_period = 1.0 / self.config.rate_hz
        self._next_master = 0.0
        self._next_replan = 0.0
        self.kinect_latest: dict[str, Sighting] = {}
        self.decision: Optional[Decision] = None
        self.inputs = ServoInputs(self.config.hold)
        self.inputs.joint_state(sim.time, sim.controller.q)
        self.paused = False
        self.refused: list[tuple[float, str]] = []   # (sim s, why) of each segment the arm refused
        continuous = load_continuous_config(controller)
        self.controller = continuous.controller
        self.handover = Handover(continuous.controller, continuous.handover)
        self.velocity_servo = VelocityServo(sim.tip_solver, sim.limits, self.config.goal,
                                            self.scheduler.planner.axis_for, continuous.servo,
                                            1.0 / float(sim.sim_cfg["joint_state_rate"]))
        self.predictors = {source: ConstantVelocityFilter(continuous.prediction) for source in ("etoh", "einh")}
        self.velocity_command: Optional[VelocityCommand] = None   # the last one sent
        self._selection: Optional[tuple[str, float]] = None      # (source, stamp) of the Master's target
        self._qd = np.zeros(6)                                   # the measured joint velocities (rad/s)

    def pause(self) -> None:
        """Stop sending segments (the runner moves the arm itself meanwhile); the trajectory
        controller runs again if the velocity servo had the arm."""
        self.paused = True
        if self.handover.phase != SEGMENTED:
            self._switch(self.handover.phase, SEGMENTED)
            self.handover.reset("paused: the runner moves the arm")

    def resume(self) -> None:
        """Servo again, planning from the measured state."""
        self.scheduler.reset()
        self.paused = False

    def _on_estimate(self, est: Estimate) -> None:
        if est.source == "etoh":
            self.master.etoh(Sighting(est.stamp, est.position_world))
        elif est.source == "einh":
            self.master.einh(Sighting(est.stamp, est.position_world,
                                      self.frustum.signed_distance(est.position_optical)))
        else:
            self.kinect_latest[est.source] = Sighting(est.stamp, est.position_world)

    def _switch(self, old: str, new: str) -> None:
        """Switch the arm's controllers from phase ``old``'s to phase ``new``'s (if they differ)."""
        if ARM_CONTROLLER[old] != ARM_CONTROLLER[new]:
            self.sim.controller.switch_controllers([ARM_CONTROLLER[new]], [ARM_CONTROLLER[old]], STRICT)
        if new == VELOCITY and old == SEGMENTED:
            self.velocity_servo.start(self._qd)
        if new == SEGMENTED:
            self.scheduler.reset()

    def _feed_prediction(self, decided: Decision) -> None:
        target = decided.target
        if target is None or decided.target_lost:
            self._selection = None
            return
        source = "einh" if decided.mode == EINH else "etoh"
        if self._selection != (source, target.stamp_s):
            self.predictors[source].update(target.stamp_s, target.position_world)
        self._selection = (source, target.stamp_s)

    def _goal_distance(self, now: float) -> float:
        """The tip's distance (m) from the goal point of the Master's target; NaN without one."""
        if self._selection is None or self.inputs.q is None:
            return float("nan")
        source, _ = self._selection
        target = self.predictors[source].predict(now)
        if target is None:
            return float("nan")
        pose = self.sim.tip_solver.fk_batch(self.inputs.q)[0]
        axis = self.scheduler.planner.axis_for(pose[:3, 3], target, pose[:3, 2])
        return float(np.linalg.norm(self.config.goal.touch_point(target, axis) - pose[:3, 3]))

    def _velocity_cycle(self, now: float) -> None:
        """One joint-state cycle of the handover and, while it has the arm, the velocity servo."""
        phase = self.handover.phase
        last = self.velocity_command
        distance = last.distance_m if phase == VELOCITY and last is not None else self._goal_distance(now)
        mode = self.decision.mode if self.decision is not None else ""
        has_target = self._selection is not None and not self.inputs.hold_reason(now)
        condition = 1.0
        if phase == SEGMENTED and self.inputs.q is not None:
            condition = float(np.linalg.cond(self.sim.tip_solver.pose_and_jacobian(self.inputs.q)[1]))
        new = self.handover.decide(now, mode, has_target, distance, last.halt if last is not None else "",
                                   float(np.max(np.abs(self._qd))), condition)
        if new != phase:
            self._switch(phase, new)
            self.velocity_command = None
        if new == SEGMENTED:
            return
        target, velocity = None, None
        if new == VELOCITY and self._selection is not None and not self.inputs.hold_reason(now):
            source, stamp = self._selection
            predictor = self.predictors[source]
            predicted = predictor.predict(now)
            target = None if predicted is None else (stamp, predicted)
            velocity = predictor.moving_velocity()
        command = self.velocity_servo.update(now, self.inputs.q, self.inputs.q_stamp_s, target, velocity)
        self.velocity_command = command
        try:
            self.sim.command_velocity(command.qd)
        except CommandRefused as err:
            self.refused.append((now, str(err)))

    def step(self) -> ServoStep:
        if self.fault is not None:
            self.fault.before_step(self)
        out = self.sim.step()
        if self.fault is not None:
            out.frames = self.fault.frames(out.frames, self.sim.time, self)
        if out.joint_state is not None:   # /joint_states and /speed_scaling_factor, at the driver's rate
            self.inputs.joint_state(out.joint_state.stamp, out.joint_state.positions)
            self._qd = np.asarray(out.joint_state.velocities[:6], dtype=float)
            self.inputs.speed_scaling(out.joint_state.stamp, self.sim.controller.speed_scaling)
        estimates = self.pipeline.feed(out)
        for est in estimates:
            self._on_estimate(est)
        now = self.sim.time
        decided = None
        if now >= self._next_master - 1e-9:
            self._next_master = now + self.master_period
            self.decision = decided = self.master.decide(now)
            # the Master's selection, as the replanner node hears it on /master/selection
            target = decided.target
            self.inputs.selection(now, target is not None, target.stamp_s if target is not None else now,
                                  target.position_world if target is not None else (0.0, 0.0, 0.0),
                                  decided.target_lost)
            self.pipeline.allowed_kinects = set(select_etoh_cameras(self.kinect_latest, now, self.master.params,
                                                                    KINECT_NAMES))
            self._feed_prediction(decided)
        if self.controller != "segmented" and out.joint_state is not None and not self.paused:
            self._velocity_cycle(now)
        sent = None
        if now >= self._next_replan - 1e-9 and self.decision is not None and not self.paused \
                and self.handover.phase == SEGMENTED:
            self._next_replan = now + self.replanner_period
            sent = servo_tick(self.scheduler, self.inputs.tick(now))
            if sent is not None:
                try:
                    self.sim.command_trajectory(sent.trajectory)
                except CommandRefused as err:
                    # as the bridge's follow_joint_trajectory does: the goal is rejected, counted in
                    # sim.refusals, the arm carries on, and the scheduler hears of it at once
                    self.refused.append((now, str(err)))
                    self.scheduler.refused(sent.index, str(err))
        return ServoStep(out, decided, sent, estimates)

    @property
    def mode(self) -> str:
        return self.master.mode
