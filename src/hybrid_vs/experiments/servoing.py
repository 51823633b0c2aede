"""The paper's servoing experiments (Table I), in-process, through the servo loop.

Ball touching (:func:`run_ball`):

The demonstrator holds the ball at a waypoint; a trial is one servoing action to it. It starts
when the demonstrator sets off for the waypoint and ends when the servo has converged, or after
the scenario's ``trial.timeout`` s. Converged means: the ball rests at the waypoint and the
servo's own view (the selected estimate's goal point against the tip) has stayed within the
goal's tolerance for ``trial.settle`` s. The trial succeeds when, at that moment, the tip is
within the tolerance (5 mm) of the ball's surface by the simulator's truth. Then the
demonstrator moves on.

Bulls-eye aiming (:func:`run_bullseye`): the bulls-eye stands at one of the scenario's
``locations``; the arm is moved (not servoed) to one of its ``start_tips``, the trackers get
``STATIC_SETTLE_S`` to see the target, and the servo takes the pointer's tip to the centre.
The trial ends as a ball trial does; a converged trial succeeds, and its error (the tip's
distance to the true centre) is the score. Trials go through every start pose at a location,
``repeats`` times, then the next location.

Straw to mouth (:func:`run_straw`): as the bulls-eye, with the smiley box (a dynamic body)
resting on a pedestal; the goal is the mouth, and the trial succeeds when the straw's tip ends
within 1 cm of the true mouth without having pushed the box.

Item to hand (:func:`run_hand`): the gripper picks the cube from its stand (moves, not servoing),
then the servo takes the tip 10 cm above the moving palm, tool down; the cube is released there
and the trial succeeds when it comes to rest on the palm.

Per trial: time to goal (sim s from the start of the trial to convergence), iterations
(segments sent), the final error (mm, truth), the time in each mode and the mode switches.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from hybrid_vs.config import ConfigError
from hybrid_vs.experiments.results import TrialResult
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.master import EINH, ETOH
from hybrid_vs.replanner import ScenarioGoal, goal_pose
from hybrid_vs.sim import props as props_mod
from hybrid_vs.sim.arm_controller import rest_to_rest
from hybrid_vs.sim.demonstrator import GatedDemonstrator
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.transforms import make_transform, rot_z

SETTLE_START_S = 1.0  # the trackers and fusion see the ball before the first trial
STATIC_SETTLE_S = 1.0  # after a start pose is reached, before the servo starts
MOVE_FRACTION = 0.8      # moves to a start pose peak at this fraction of the limits
HISTORY_PERIOD_S = 0.04  # the plots' time step


@dataclass(frozen=True)
class TrialRules:
    """How long a trial may last (s) and how long the servo must stay converged (s)."""

    timeout_s: float = 20.0
    settle_s: float = 0.5

    @classmethod
    def of(cls, scenario: dict) -> "TrialRules":
        spec = scenario.get("trial", {})
        return cls(float(spec.get("timeout", cls.timeout_s)), float(spec.get("settle", cls.settle_s)))


def run_ball(sim: Simulation, mode: str, trials: int,
             progress: Optional[Callable[[list], None]] = None) -> list[TrialResult]:
    """Run ``trials`` servoing actions, one per waypoint in order (cycling), in ``mode``."""
    spec = sim.scenario["demonstrator"]
    waypoints = np.asarray(sim.demonstrator.waypoints, dtype=float)
    demo = GatedDemonstrator(waypoints, float(spec["speed"]), loop=True)
    sim.demonstrator = demo
    rules = TrialRules.of(sim.scenario)
    loop = ServoLoop(sim, mode)
    planner = loop.scheduler.planner
    goal = loop.config.goal
    while sim.time < SETTLE_START_S:
        loop.step()
    results: list[TrialResult] = []
    for k in range(trials):
        if k > 0:
            demo.release(sim.time)
        results.append(_trial(k, loop, planner, goal, demo, rules))
        if progress is not None:
            progress(results)
    return results


class TrialMonitor:
    """Watches one servoing action and scores it (see the module docstring). ROS-free: the
    in-process runner feeds it every simulator step, the ROS runner node at its rate."""

    def __init__(self, trial: int, start_s: float, goal: ScenarioGoal, axis_for: Callable, rules: TrialRules,
                 segments0: int, switches0: int, success_on_convergence: bool = False) -> None:
        """``success_on_convergence``: a converged trial succeeds whatever its error (the
        bulls-eye, whose score is the error itself); else it must end within the tolerance."""
        self.trial, self.start_s, self.goal, self.axis_for, self.rules = trial, start_s, goal, axis_for, rules
        self.success_on_convergence = success_on_convergence
        self.segments0, self.switches0 = segments0, switches0
        self.time_in = {ETOH: 0.0, EINH: 0.0}
        self.within_since: Optional[float] = None
        self.converged_at: Optional[float] = None
        self.last: Optional[tuple] = None   # (t, tip, target truth, segments, switches)
        self.history: list = []             # (t, truth distance m, mode, tip, estimate), for the plots

    def update(self, t: float, dt: float, tip: np.ndarray, truth: np.ndarray, estimate: Optional[np.ndarray],
               mode: str, arrived: bool, segments: int, switches: int) -> bool:
        """Feed the state at time t (s); True when the trial is over (converged or timed out)."""
        self.time_in[mode] = self.time_in.get(mode, 0.0) + dt
        self.last = (t, np.asarray(tip, dtype=float), np.asarray(truth, dtype=float), segments, switches)
        if not self.history or t - self.history[-1][0] >= HISTORY_PERIOD_S:
            self.history.append((t, self.goal.error_m(tip, truth), mode, self.last[1],
                                 None if estimate is None else np.asarray(estimate, dtype=float)))
        estimated = None
        if estimate is not None:
            estimated = float(np.linalg.norm(self.goal.touch_point(estimate, self.axis_for(tip, estimate)) - tip))
        if arrived and estimated is not None and estimated < self.goal.tolerance_m:
            self.within_since = t if self.within_since is None else self.within_since
            if t - self.within_since >= self.rules.settle_s:
                self.converged_at = t
                return True
        else:
            self.within_since = None
        return t - self.start_s >= self.rules.timeout_s

    def result(self) -> TrialResult:
        """The trial's row: success, time to goal, iterations, final error (truth), modes."""
        _, tip, truth, segments, switches = self.last
        error_m = self.goal.error_m(tip, truth)
        converged = self.converged_at is not None
        success = converged and (self.success_on_convergence or error_m < self.goal.tolerance_m)
        return TrialResult(self.trial, success,
                           time_to_goal_s=self.converged_at - self.start_s if converged else None,
                           iterations=segments - self.segments0, error_mm=1000.0 * error_m,
                           time_etoh_s=self.time_in[ETOH], time_einh_s=self.time_in[EINH],
                           switches=switches - self.switches0,
                           note="" if converged else f"no convergence within {self.rules.timeout_s:.0f} s",
                           history=self.history)


def _trial(k: int, loop: ServoLoop, planner, goal: ScenarioGoal, demo: GatedDemonstrator,
           rules: TrialRules) -> TrialResult:
    sim = loop.sim
    monitor = TrialMonitor(k, sim.time, goal, planner.axis_for, rules, loop.scheduler.status.segments_sent,
                           loop.master.switches)
    return _servo_until_done(loop, monitor, lambda: demo.position(sim.time), lambda: demo.arrived(sim.time))


def _servo_until_done(loop: ServoLoop, monitor: TrialMonitor, truth: Callable[[], np.ndarray],
                      arrived: Callable[[], bool]) -> TrialResult:
    """Step the servo loop, feeding ``monitor``, until the trial is over; its result."""
    sim = loop.sim
    while True:
        loop.step()
        d = loop.decision
        estimate = None if d is None or d.target is None or d.target_lost else d.target.position_world
        if monitor.update(sim.time, sim.dt, sim.tip_position(sim.controller.q), truth(), estimate, loop.mode,
                          arrived(), loop.scheduler.status.segments_sent, loop.master.switches):
            return monitor.result()


def run_bullseye(sim: Simulation, mode: str, trials: int,
                 progress: Optional[Callable[[list], None]] = None) -> list[TrialResult]:
    """Run ``trials`` bulls-eye trials (locations x start poses x repeats, cycling), in ``mode``."""
    yaw = float(sim.scenario["target_pose"].get("yaw", 0.0))

    def place(location: np.ndarray) -> None:
        sim.place_fixed_target(make_transform(rot_z(yaw), location))

    def truth() -> np.ndarray:
        return sim.world.prop_pose(sim.target)[:3, 3]

    return _static_target_trials(sim, mode, trials, progress, place, truth, success_on_convergence=True)


def run_straw(sim: Simulation, mode: str, trials: int,
              progress: Optional[Callable[[list], None]] = None) -> list[TrialResult]:
    """Run ``trials`` straw-to-mouth trials: the smiley box rests on its pedestal at each of the
    scenario's locations, facing the arm. A trial succeeds when the straw's tip ends within the
    goal's tolerance of the true mouth and the box has not moved more than ``pushed_m``."""
    yaw = float(sim.scenario["target_pose"].get("yaw", 0.0))
    pushed_m = float(sim.scenario.get("pushed_m", 0.01))
    mouth_in_box = np.asarray(props_mod.SMILEY_MOUTH_IN_BOX)
    rest: dict = {}

    def place(location: np.ndarray) -> None:
        box_bottom = location[2] - props_mod.SMILEY_BOX_M / 2
        sim.world.place("pedestal", [location[0], location[1], box_bottom - 0.001])
        sim.place_fixed_target(make_transform(rot_z(yaw), location))
        rest.clear()

    def truth() -> np.ndarray:
        world_T_box = sim.world.prop_pose(sim.target)
        if "box" not in rest:
            rest["box"] = world_T_box[:3, 3].copy()  # settled on the pedestal when the trial starts
        rest["moved_m"] = max(rest.get("moved_m", 0.0), float(np.linalg.norm(world_T_box[:3, 3] - rest["box"])))
        return world_T_box[:3, :3] @ mouth_in_box + world_T_box[:3, 3]

    def check(result: TrialResult) -> TrialResult:
        moved = rest.get("moved_m", 0.0)
        if moved > pushed_m:
            result.success = False
            result.note = (result.note + "; " if result.note else "") + f"pushed the box {1000 * moved:.0f} mm"
        return result

    return _static_target_trials(sim, mode, trials, progress, place, truth, check=check)


def _static_target_trials(sim: Simulation, mode: str, trials: int, progress: Optional[Callable[[list], None]],
                          place: Callable[[np.ndarray], None], truth: Callable[[], np.ndarray],
                          success_on_convergence: bool = False,
                          check: Callable[[TrialResult], TrialResult] = lambda r: r) -> list[TrialResult]:
    """Trials on a target that stands still: for each, place the target at a location, move the
    arm to a start pose, let the trackers settle, then servo (see the module docstring)."""
    scenario = sim.scenario
    locations = np.asarray(scenario["locations"], dtype=float)
    start_tips = np.asarray(scenario["start_tips"], dtype=float)
    repeats = int(scenario.get("repeats", 1))
    rules = TrialRules.of(scenario)
    loop = ServoLoop(sim, mode)
    planner = loop.scheduler.planner
    orientation = sim.tip_solver.fk(sim.controller.q)[:3, :3]
    start_qs = []
    for tip in start_tips:
        q = sim.tip_solver.solve(make_transform(orientation, tip), sim.controller.q)
        if q is None:
            raise ConfigError(f"scenario {sim.scenario_name}: start tip {tip.tolist()} has no IK in the home "
                              "orientation")
        start_qs.append(q)
    per_location = len(start_tips) * repeats
    results: list[TrialResult] = []
    for k in range(trials):
        location = locations[(k // per_location) % len(locations)]
        loop.pause()
        # To the start pose first: the target's new place may be where the tool ended.
        _move_and_wait(loop, start_qs[k % len(start_tips)])
        place(location)
        end = sim.time + STATIC_SETTLE_S
        while sim.time < end:
            loop.step()
        loop.resume()
        monitor = TrialMonitor(k, sim.time, loop.config.goal, planner.axis_for, rules,
                               loop.scheduler.status.segments_sent, loop.master.switches,
                               success_on_convergence=success_on_convergence)
        results.append(check(_servo_until_done(loop, monitor, truth, lambda: True)))
        if progress is not None:
            progress(results)
    return results


def run_hand(sim: Simulation, mode: str, trials: int,
             progress: Optional[Callable[[list], None]] = None) -> list[TrialResult]:
    """Run ``trials`` item-to-hand deliveries: pick the cube from its stand, servo 10 cm above the
    moving palm with the tool down, release; success when the cube comes to rest on the palm."""
    scenario = sim.scenario
    pick = scenario["pick"]
    cube_at = np.asarray(pick["cube"], dtype=float)
    demo = GatedDemonstrator(np.asarray(sim.demonstrator.waypoints, dtype=float),
                             float(scenario["demonstrator"]["speed"]), loop=True)
    sim.demonstrator = demo
    rules = TrialRules.of(scenario)
    loop = ServoLoop(sim, mode)
    planner = loop.scheduler.planner
    goal = loop.config.goal
    down = goal_pose(np.zeros(3), np.array([0.0, 0.0, -1.0]))[:3, :3]
    q_above = _ik(sim, make_transform(down, cube_at + [0.0, 0.0, float(pick["above"])]))
    q_grasp = _ik(sim, make_transform(down, cube_at), q_above)
    results: list[TrialResult] = []
    for k in range(trials):
        loop.pause()
        # Pick: the cube on its stand, the gripper open above it, down, close, up.
        sim.release()
        sim.set_gripper(0.0)
        sim.world.place("pedestal", cube_at - [0.0, 0.0, props_mod.CUBE_M / 2 + 0.001])
        sim.world.place("cube", cube_at)
        for q, then in ((q_above, None), (q_grasp, "grasp"), (q_above, None)):
            _move_and_wait(loop, q)
            if then == "grasp":
                sim.set_gripper(float(pick["grip"]))
                sim.grasp("cube")
        if k > 0:
            demo.release(sim.time)
        loop.resume()
        monitor = TrialMonitor(k, sim.time, goal, planner.axis_for, rules, loop.scheduler.status.segments_sent,
                               loop.master.switches, success_on_convergence=True)
        result = _servo_until_done(loop, monitor, lambda: sim.world.prop_pose("hand")[:3, 3],
                                   lambda: demo.arrived(sim.time))
        # Release where the servo ended, and see where the cube comes to rest.
        loop.pause()
        sim.release()
        sim.set_gripper(0.0)
        end = sim.time + float(scenario.get("rest_s", 1.5))
        while sim.time < end:
            loop.step()
        on_palm, where = _on_palm(sim)
        result.success = result.success and on_palm
        if not on_palm:
            result.note = (result.note + "; " if result.note else "") + where
        results.append(result)
        if progress is not None:
            progress(results)
    return results


def _ik(sim: Simulation, world_T_tip: np.ndarray, seed: Optional[np.ndarray] = None) -> np.ndarray:
    q = sim.tip_solver.solve(world_T_tip, sim.controller.q if seed is None else seed)
    if q is None:
        raise ConfigError(f"scenario {sim.scenario_name}: no IK for the tip at {world_T_tip[:3, 3].round(3).tolist()}")
    return q


def _move_and_wait(loop: ServoLoop, q_goal: np.ndarray) -> None:
    """Move the arm to ``q_goal`` (rad) from rest to rest, the servo paused, and wait there."""
    sim = loop.sim
    move = rest_to_rest(sim.controller.q, q_goal, sim.limits, sim.tip_position, MOVE_FRACTION)
    sim.command_trajectory(move)
    end = sim.time + move.duration + 0.1
    while sim.time < end:
        loop.step()


def _on_palm(sim: Simulation) -> tuple[bool, str]:
    """Whether the cube rests on the palm, and where it is if not."""
    hand_T_cube = np.linalg.inv(sim.world.prop_pose("hand")) @ sim.world.prop_pose("cube")
    x, y, z = hand_T_cube[:3, 3]
    half_x, half_y, top = props_mod.PALM_HALF_M
    if abs(x) <= half_x and abs(y) <= half_y and top <= z <= top + props_mod.CUBE_M:
        return True, ""
    return False, f"the cube came to rest {1000 * np.hypot(x, y):.0f} mm from the palm's centre, {1000 * (z - top):.0f} mm above it"
