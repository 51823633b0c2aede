"""The servo loop in-process: the simulator's frames through the perception pipeline, the
Master's switching and the segment scheduler, back to the simulated arm. These are the cores
that the ROS nodes run, at the rates of config/master.yaml and config/replanner.yaml, on sim
time.

With ``controller="hybrid"`` (config/velocity_servo.yaml) the final approach is the velocity
servo's (:mod:`hybrid_vs.planning.continuous`, as the replanner node runs it): at every joint
state it aims at the Master's target as predicted for now (:mod:`hybrid_vs.perception.prediction`)
and commands the velocity controller, switching the arm's controllers as the driver's controller
manager does.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional

import numpy as np

from hybrid_vs.arm.controllers import STRICT, SwitchRefused
from hybrid_vs.arm.trajectory import CommandRefused
from hybrid_vs.calibration.online import KinectRefiner
from hybrid_vs.config import load_config
from hybrid_vs.description import KINECT_NAMES
from hybrid_vs.experiments.pipeline import Estimate, PerceptionPipeline
from hybrid_vs.master import EINH, Decision, MasterParams, MasterStateMachine, Sighting, select_etoh_cameras
from hybrid_vs.perception.trackers import Frustum
from hybrid_vs.planning.continuous import ContinuousServo, ControllerSwitch
from hybrid_vs.planning.handover import SEGMENTED, Handover, load_continuous_config
from hybrid_vs.planning.hold import ServoInputs
from hybrid_vs.planning.replanner import ReplannerConfig, Segment, SegmentPlanner, SegmentScheduler, servo_tick
from hybrid_vs.planning.velocity import VelocityCommand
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
                 fault: Optional["Fault"] = None, controller: Optional[str] = None,
                 refiner: Optional[KinectRefiner] = None) -> None:
        """``fault`` (hybrid_vs.experiments.faults) acts on the world and the frames, if given;
        ``controller``: 'segmented' or 'hybrid' (None: config/velocity_servo.yaml's);
        ``refiner``: refines the Kinects' poses from the stereo while in EinH, and the pipeline
        uses them (None: the calibration's throughout)."""
        self.sim = sim
        self.fault = fault
        self.pipeline = pipeline or PerceptionPipeline(sim)
        self.refiner = refiner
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
        self.continuous = ContinuousServo(sim.tip_solver, sim.limits, self.config.goal,
                                          self.scheduler.planner.axis_for, continuous,
                                          1.0 / float(sim.sim_cfg["joint_state_rate"]),
                                          (self.config.segments.approach_clearance_m,
                                           self.config.segments.approach_margin_m))
        self._qd = np.zeros(6)                                   # the measured joint velocities (rad/s)

    @property
    def handover(self) -> Handover:
        return self.continuous.handover

    @property
    def velocity_command(self) -> Optional[VelocityCommand]:
        """The last command of the velocity servo (None: the trajectory controller has the arm)."""
        return self.continuous.command

    def pause(self) -> None:
        """Stop sending segments (the runner moves the arm itself meanwhile); the trajectory
        controller runs again if the velocity servo had the arm."""
        self.paused = True
        self._switch(self.continuous.hand_back("paused: the runner moves the arm"))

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
            if self.refiner is not None and self.master.mode == EINH:
                self.refiner.stereo(est.stamp, est.position_world)
        else:
            self.kinect_latest[est.source] = Sighting(est.stamp, est.position_world)
            if self.refiner is not None and est.position_optical is not None:
                self.refiner.kinect(est.source, est.stamp, est.position_optical)

    def _switch(self, switch: Optional[ControllerSwitch]) -> None:
        """Switch the arm's controllers as the continuous servo asked (if it did)."""
        if switch is None:
            return
        try:
            self.sim.controller.switch_controllers([switch.start], [switch.stop], STRICT)
        except SwitchRefused as err:
            self.continuous.switch_failed(str(err))

    def _velocity_cycle(self, now: float) -> None:
        """One joint-state cycle of the handover and, while it has the arm, the velocity servo."""
        step = self.continuous.cycle(now, self.inputs, self._qd)
        self._switch(step.switch)
        if step.replan:
            self.scheduler.reset()
        if step.command is None or self.continuous.phase == SEGMENTED:
            return
        try:
            self.sim.command_velocity(step.command.qd)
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
            self.continuous.selection(decided.mode, target.stamp_s if target is not None else now,
                                      target.position_world if target is not None else None, decided.target_lost)
            if self.refiner is not None:
                for name in self.refiner.update(now):
                    self.pipeline.set_kinect_pose(name, self.refiner.world_T_optical[name])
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
                    self.scheduler.refused(sent.index, str(err), now)
        return ServoStep(out, decided, sent, estimates)

    @property
    def mode(self) -> str:
        return self.master.mode
