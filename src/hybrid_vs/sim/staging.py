"""The experimenter between servoing actions, in the simulator: what is done before a trial
(carry the ball on, place the bulls-eye, move the arm to a start pose, pick the cube) and after
it (release the cube), and what the simulator's truth says at the end (the box pushed, the
cube on the palm). For the tracking experiments, where nothing servos, the experimenter also
makes the measured motion (:class:`TrackingStage`).

A resumed experiment (:meth:`Stage.start_at`) starts trial k with the world as the set-up of
trial k expects it. Both experiment runners use one :class:`Stage` per scenario: the in-process runner steps it
with the simulator, the pybullet bridge steps it on the sim/trial action (BEGIN, END). Call
:meth:`Stage.step` before every ``Simulation.step``; :attr:`Stage.busy` says whether what was
asked is still going on. ROS-free.

Set-ups:

- ball: trial 0 starts once the trackers have seen the ball (``SETTLE_START_S`` of sim time);
  each later trial k releases the gated demonstrator toward waypoint k (cycling). The servo runs
  throughout.
- bullseye, straw: the servo paused, the arm moves (rest to rest, not servoed) to one of the
  scenario's ``start_tips`` (through the home pose when the straight move in joint space
  would take the tip out of the workcell's bounds), the target is placed at one of its ``locations`` (the straw's box
  on its pedestal), and the trackers get ``STATIC_SETTLE_S``. Trials go through every start
  pose at a location, ``repeats`` times, then the next location.
- hand: the servo paused, the gripper picks the cube from its stand (above, down, close, up),
  then the demonstrator carries the hand to location k. After the trial the cube is
  released and left ``rest_s`` to come to rest.
- follow: BEGIN carries the ball onto the run's path start and holds it there (the runner waits
  for the servo to catch it), END carries it round the path for the scenario's ``duration_s``
  (see :class:`FollowStage`). The servo runs throughout.
- tracking_etoh, tracking_einh, tracking_etoh_corners: BEGIN brings the target into the trial's
  view (the tip to the path's start, the sensor to a viewpoint, the demonstrator's next hold),
  END makes the measured leg (see :class:`TrackingStage`).
"""
from __future__ import annotations

from collections import deque
from typing import Callable, Optional, Sequence

import numpy as np

from hybrid_vs.arm.trajectory import CommandRefused, Trajectory, check_trajectory, rest_to_rest
from hybrid_vs.calibration.io import nominal_calibration
from hybrid_vs.config import ConfigError
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.planning.replanner import goal_pose
from hybrid_vs.sim import props as props_mod
from hybrid_vs.sim.demonstrator import GatedDemonstrator, PathDemonstrator
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.transforms import invert, look_at_rotation, make_transform, rot_y, rot_z

SETTLE_START_S = 1.0   # the trackers and fusion see the ball before the first trial
STATIC_SETTLE_S = 1.0  # after a static target is placed, before the servo starts
MOVE_FRACTION = 0.8    # moves to a start pose peak at this fraction of the limits
MOVE_MARGIN_S = 0.1    # waited after a move's planned end
PLACE_SPEED_MPS = 0.2  # the tracking experiments' moves into place keep the tip under this
PATH_SETTLE_S = 0.5    # tracking_etoh: after the move to the path's start, before the first leg
LINE_MARGIN_S = 0.2    # tracking_etoh: a leg's measure goes on this long after the line's end
VIEW_SETTLE_S = 0.3    # tracking_einh: after the move to a viewpoint, before its hold


class Stage:
    """A scenario's set-up and scoring (see the module docstring). Subclasses queue actions."""

    pauses_servo = False            # the servo must not command the arm while the stage works
    moving_target = False           # the target travels between trials: wait for its arrival
    success_on_convergence = False  # a converged trial succeeds whatever its error (the bulls-eye)

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self._queue: deque = deque()
        self._waiting: Optional[Callable[[], bool]] = None
        self.first_trial = 0

    # --- what the runners call ----------------------------------------------------------------------
    def start_at(self, trial: int) -> None:
        """Resume an interrupted experiment at ``trial``: the world as that trial's set-up expects
        it (the demonstrator at the previous trial's waypoint). Call once, before the first
        :meth:`begin`."""
        self.first_trial = trial

    def begin(self, trial: int) -> None:
        """Queue the set-up of ``trial`` (0-based)."""

    def end(self, trial: int) -> None:
        """Queue what follows ``trial`` once the servo has finished it."""

    def truth(self) -> np.ndarray:
        """The goal's true position (m, world) that the trial is scored against."""
        return self.sim.world.prop_pose(self.sim.target)[:3, 3].copy()

    def arrived(self) -> bool:
        """Whether the target rests where the trial wants it."""
        demo = self.sim.demonstrator
        return demo.arrived(self.sim.time) if isinstance(demo, GatedDemonstrator) else True

    def set_up(self) -> tuple[bool, str]:
        """Whether the set-up that :meth:`begin` queued could be done, once it is: (ready, why not)."""
        return True, ""

    def outcome(self) -> tuple[bool, str]:
        """What the truth says after :meth:`end` is done: (nothing went wrong, why if it did)."""
        return True, ""

    def abort(self) -> None:
        """Drop what is queued or going on (a set-up that failed)."""
        self._queue.clear()
        self._waiting = None

    @property
    def busy(self) -> bool:
        return self._waiting is not None or bool(self._queue)

    def step(self) -> None:
        """Run the queued actions that are due; call before every simulator step."""
        while True:
            if self._waiting is not None:
                if not self._waiting():
                    return
                self._waiting = None
            if not self._queue:
                return
            action = self._queue.popleft()
            self._waiting = action()

    def run_until_idle(self, step: Callable[[], object]) -> None:
        """Step the stage and ``step()`` (one simulator step, with whatever the runner feeds on
        it) until what was asked is done; a move the arm refuses raises CommandRefused."""
        self.step()
        while self.busy:
            step()
            self.step()

    # --- actions: each returns None (done) or a predicate that says when it is done ------------
    def _do(self, fn: Callable[[], object]) -> None:
        """Queue ``fn``, done at once (its return value is ignored)."""
        def start():
            fn()
        self._queue.append(start)

    def _wait_until(self, time_s_of: Callable[[], float]) -> None:
        def start():
            until = time_s_of()
            return lambda: self.sim.time >= until - 1e-9
        self._queue.append(start)

    def _wait(self, duration_s: float) -> None:
        self._wait_until(lambda: self.sim.time + duration_s)

    def _move(self, q_goal: np.ndarray, max_tip_speed: Optional[float] = None) -> None:
        """Move the arm from rest to rest to ``q_goal`` (rad), the tip under ``max_tip_speed``
        (m/s) if given, and wait until it has arrived. When the straight move would break a limit
        (its tip out of the bounds, where the last trial ended low and the start pose is across
        the cell), it goes through the home pose; a move that the controller still refuses raises
        CommandRefused."""
        self._queue.append(self._move_action(lambda: q_goal, via_home=True, max_tip_speed=max_tip_speed))

    def _move_action(self, q_goal_of: Callable[[], Optional[np.ndarray]], via_home: bool,
                     max_tip_speed: Optional[float] = None) -> Callable:
        def start():
            sim, controller = self.sim, self.sim.controller
            q_goal = q_goal_of()
            if q_goal is None:   # nowhere to go (the subclass has said why)
                return None
            move = rest_to_rest(controller.q, q_goal, sim.limits, sim.tip_position, MOVE_FRACTION, max_tip_speed)
            if via_home:
                try:
                    check_trajectory(move, controller.limits, controller.tip_of, controller.tolerances,
                                     controller.tips_of)
                except CommandRefused:   # home first; the straight move from there comes next
                    move = rest_to_rest(controller.q, sim.home_q, sim.limits, sim.tip_position, MOVE_FRACTION,
                                        max_tip_speed)
                    self._queue.appendleft(self._move_action(lambda: q_goal, False, max_tip_speed))
            sim.command_trajectory(move)
            until = sim.time + move.duration + MOVE_MARGIN_S
            return lambda: sim.time >= until - 1e-9
        return start

    def _ik(self, world_T_tip: np.ndarray, seed: Optional[np.ndarray] = None) -> np.ndarray:
        sim = self.sim
        q = sim.tip_solver.solve(world_T_tip, sim.controller.q if seed is None else seed)
        if q is None:
            raise ConfigError(f"scenario {sim.scenario_name}: no IK for the tip at "
                              f"{world_T_tip[:3, 3].round(3).tolist()} in the stage's orientation")
        return q


class CarriedTargetStage(Stage):
    """A target that the demonstrator carries to waypoint k for trial k (cycling), and holds
    there until the next trial (a GatedDemonstrator)."""

    moving_target = True

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        demo = sim.demonstrator
        sim.demonstrator = GatedDemonstrator(np.asarray(demo.waypoints, dtype=float), float(demo.speed_mps),
                                             loop=True)

    def start_at(self, trial: int) -> None:
        super().start_at(trial)
        if trial > 0:
            self.sim.demonstrator.jump_to(trial - 1)

    def carry_on(self, trial: int) -> None:
        """Queue the demonstrator's leg to trial's waypoint (none for trial 0: it is there)."""
        if trial > 0:
            self._do(lambda: self.sim.carry_target(trial))


class BallStage(CarriedTargetStage):
    """The ball: the gated demonstrator carries it from waypoint to waypoint. The ball is held by
    a hand, not fixed: a trial fails when the tip pushed it more than the scenario's ``pushed_m``
    (5 mm) from where the hand holds it (or, where it does not yield, went that deep into it)."""

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        self.pushed_m = float(sim.scenario.get("pushed_m", 0.005))
        self._held_still = False

    def begin(self, trial: int) -> None:
        if trial == self.first_trial:
            self._wait_until(lambda: max(self.sim.time, SETTLE_START_S))
        self._held_still = False
        self.carry_on(trial)

    def step(self) -> None:
        super().step()
        # the push counts from when the demonstrator holds the ball still at the waypoint (they
        # take a fresh hold there); what the ball met while carried is the demonstrator's doing
        if not self._held_still and not self.busy and self.arrived():
            self._held_still = True
            self.sim.reset_push()

    @property
    def held_still(self) -> bool:
        """Whether the demonstrator holds the ball still at this trial's waypoint (the push
        counts from then)."""
        return self._held_still

    def outcome(self) -> tuple[bool, str]:
        if self.sim.push_m > self.pushed_m:
            return False, f"pushed the ball {1000 * self.sim.push_m:.1f} mm"
        return True, ""


def follow_plan(scenario: dict, tcp_speed_limit: float, speeds: Optional[Sequence[float]] = None,
                paths: Optional[Sequence[str]] = None) -> list[tuple[str, float]]:
    """The runs (path name, speed m/s) in order: each of ``paths`` (default: the scenario's) at
    each of ``speeds`` (default: its ``speeds_mps``). ValueError naming a path the scenario lacks
    or a speed outside (0, ``tcp_speed_limit``]."""
    speeds = [float(s) for s in (scenario["speeds_mps"] if speeds is None else speeds)]
    paths = list(scenario["paths"] if paths is None else paths)
    for name in paths:
        if name not in scenario["paths"]:
            raise ValueError(f"path {name!r} is not one of {', '.join(scenario['paths'])}")
    for speed in speeds:
        if not 0.0 < speed <= tcp_speed_limit:
            raise ValueError(f"speed {speed} m/s: must be in (0, tcp_speed_limit {tcp_speed_limit}]")
    return [(name, speed) for speed in speeds for name in paths]


def path_demonstrator(sim: Simulation, spec: dict, speed_mps: float, lead_in_s: float) -> PathDemonstrator:
    """A demonstrator that carries the ball from where it is onto the start of the path ``spec``
    (a scenario's ``paths`` entry) over ``lead_in_s`` (s), holds it there until started, then
    goes round it at ``speed_mps`` (m/s); given to ``sim``."""
    demo = PathDemonstrator(str(spec["kind"]), np.asarray(spec["centre"], dtype=float), float(spec["width_m"]),
                            float(spec["height_m"]), speed_mps, lead_from_s=sim.time,
                            from_position=sim.demonstrator.position(sim.time), lead_in_s=lead_in_s)
    sim.demonstrator = demo
    return demo


class FollowStage(Stage):
    """follow, through ROS (the in-process runner drives the demonstrator itself,
    :mod:`hybrid_vs.experiments.follow`): trial k is run k of :func:`follow_plan` on the
    scenario as given (the bridge may have set one speed or a shorter ``duration_s``). BEGIN
    carries the ball from where it is onto the path's start over ``lead_in_s`` and holds it
    there; END starts it round the path (its :attr:`demo`'s ``start_s``) and is done after
    ``duration_s``."""

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        self.plan = follow_plan(sim.scenario, sim.limits.tcp_speed_limit)
        self.duration_s = float(sim.scenario["duration_s"])
        self.lead_in_s = float(sim.scenario["lead_in_s"])
        self.demo: Optional[PathDemonstrator] = None

    def begin(self, trial: int) -> None:
        sim = self.sim

        def start():
            name, speed = self.plan[trial % len(self.plan)]
            self.demo = path_demonstrator(sim, sim.scenario["paths"][name], speed, self.lead_in_s)
            at_start = self.demo.at_start_s
            return lambda: sim.time >= at_start - 1e-9
        self._queue.append(start)

    def end(self, trial: int) -> None:
        sim = self.sim

        def start():
            if self.demo is None:
                return None
            self.demo.start(sim.time)
            until = sim.time + self.duration_s
            return lambda: sim.time >= until - 1e-9
        self._queue.append(start)


class StaticStage(Stage):
    """The bulls-eye (and the straw's box): a fixed target at the scenario's locations, the arm
    moved to a start pose before each trial."""

    pauses_servo = True
    success_on_convergence = True

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        scenario = sim.scenario
        self.locations = np.asarray(scenario["locations"], dtype=float)
        start_tips = np.asarray(scenario["start_tips"], dtype=float)
        self.repeats = int(scenario.get("repeats", 1))
        self.yaw = float(scenario["target_pose"].get("yaw", 0.0))
        orientation = sim.tip_solver.fk(sim.controller.q)[:3, :3]
        self.start_qs = [self._ik(make_transform(orientation, tip)) for tip in start_tips]

    def location(self, trial: int) -> np.ndarray:
        """The target's place (m, world) for ``trial``."""
        per_location = len(self.start_qs) * self.repeats
        return self.locations[(trial // per_location) % len(self.locations)]

    def place(self, location: np.ndarray) -> None:
        self.sim.place_fixed_target(make_transform(rot_z(self.yaw), location))

    def begin(self, trial: int) -> None:
        # To the start pose first: the target's new place may be where the tool ended.
        self._move(self.start_qs[trial % len(self.start_qs)])
        location = self.location(trial)
        self._do(lambda: self.place(location))
        self._wait(STATIC_SETTLE_S)


class StrawStage(StaticStage):
    """The smiley box on its pedestal; the goal is the mouth. As the paper scores it, the straw
    must touch the face within the mouth's outline: at the end, the straw's tip lies within
    ``touch_m`` (2 mm) of the mouth's surface, and inside its outline. And it must not push the
    box: a trial fails when the box has moved more than the scenario's ``pushed_m`` from where it
    settled."""

    touch_m = 0.002   # the tip this near the surface touches it (the straw's end is 6 mm across)

    success_on_convergence = False

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        self.pushed_m = float(sim.scenario.get("pushed_m", 0.01))
        self.mouth_in_box = np.asarray(props_mod.SMILEY_MOUTH_IN_BOX, dtype=float)
        self.box_rest: Optional[np.ndarray] = None
        self.moved_m = 0.0

    def place(self, location: np.ndarray) -> None:
        box_bottom = location[2] - props_mod.SMILEY_BOX_M / 2
        self.sim.world.place("pedestal", [location[0], location[1], box_bottom - 0.001])
        super().place(location)

    def begin(self, trial: int) -> None:
        super().begin(trial)
        self._do(self._settled)

    def _settled(self) -> None:
        self.box_rest = self.sim.world.prop_pose(self.sim.target)[:3, 3].copy()
        self.moved_m = 0.0

    def step(self) -> None:
        super().step()
        if self.box_rest is not None and not self.busy:
            box = self.sim.world.prop_pose(self.sim.target)[:3, 3]
            self.moved_m = max(self.moved_m, float(np.linalg.norm(box - self.box_rest)))

    def truth(self) -> np.ndarray:
        world_T_box = self.sim.world.prop_pose(self.sim.target)
        return world_T_box[:3, :3] @ self.mouth_in_box + world_T_box[:3, 3]

    def mouth_contact(self) -> tuple[float, float, float]:
        """Where the straw's tip is against the mouth (m): its height above the mouth's surface
        (negative inside), and how far beyond the mouth's outline it lies sideways and up or
        down (0 within it)."""
        world_T_box = self.sim.world.prop_pose(self.sim.target)
        tip = invert(world_T_box) @ np.append(self.sim.true_tip_position(), 1.0)
        centre = np.asarray(props_mod.SMILEY_MOUTH_IN_BOX, dtype=float)
        half_w, half_h = props_mod.SMILEY_MOUTH_HALF_M
        above = float(tip[0] - (centre[0] + props_mod.SMILEY_MOUTH_THICK_M / 2))
        return (above, max(0.0, abs(float(tip[1] - centre[1])) - half_w),
                max(0.0, abs(float(tip[2] - centre[2])) - half_h))

    def outcome(self) -> tuple[bool, str]:
        if self.moved_m > self.pushed_m:
            return False, f"pushed the box {1000 * self.moved_m:.0f} mm"
        above, side, up = self.mouth_contact()
        if above > self.touch_m:
            return False, f"the straw stopped {1000 * above:.1f} mm short of the mouth"
        if side > 0.0 or up > 0.0:
            return False, f"the straw touched the face {1000 * max(side, up):.1f} mm outside the mouth"
        return True, ""


class HandStage(CarriedTargetStage):
    """Item to hand: pick the cube, let the demonstrator carry the hand on, release after."""

    pauses_servo = True
    success_on_convergence = True

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        scenario = sim.scenario
        self.pick = scenario["pick"]
        self.cube_at = np.asarray(self.pick["cube"], dtype=float)
        self.rest_s = float(scenario.get("rest_s", 1.5))
        down = goal_pose(np.zeros(3), np.array([0.0, 0.0, -1.0]))[:3, :3]
        self.q_above = self._ik(make_transform(down, self.cube_at + [0.0, 0.0, float(self.pick["above"])]))
        self.q_grasp = self._ik(make_transform(down, self.cube_at), self.q_above)

    def begin(self, trial: int) -> None:
        sim = self.sim

        def reset():
            sim.release()
            sim.set_gripper(0.0)
            sim.world.place("pedestal", self.cube_at - [0.0, 0.0, props_mod.CUBE_M / 2 + 0.001])
            sim.world.place("cube", self.cube_at)

        def close():
            sim.set_gripper(float(self.pick["grip"]))
            sim.grasp("cube")

        self._do(reset)
        self._move(self.q_above)
        self._move(self.q_grasp)
        self._do(close)
        self._move(self.q_above)
        self.carry_on(trial)

    def end(self, trial: int) -> None:
        def let_go():
            self.sim.release()
            self.sim.set_gripper(0.0)
        self._do(let_go)
        self._wait(self.rest_s)

    def outcome(self) -> tuple[bool, str]:
        """Whether the cube rests on the palm, and where it is if not."""
        world = self.sim.world
        hand_T_cube = np.linalg.inv(world.prop_pose("hand")) @ world.prop_pose("cube")
        x, y, z = hand_T_cube[:3, 3]
        half_x, half_y, top = props_mod.PALM_HALF_M
        if abs(x) <= half_x and abs(y) <= half_y and top <= z <= top + props_mod.CUBE_M:
            return True, ""
        return False, (f"the cube came to rest {1000 * np.hypot(x, y):.0f} mm from the palm's centre, "
                       f"{1000 * (z - top):.0f} mm above it")


class TrackingStage(Stage):
    """The tracking experiments (:mod:`hybrid_vs.experiments.tracking`), with no servo running:
    :meth:`begin` brings the target into trial k's view, unscored; :meth:`end` runs the measured
    leg (the line at the path's speed, the hold at a viewpoint or a corner) and is done when it
    is over. The runners score the estimates stamped between the two."""

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        self._why = ""            # why the set-up or the leg could not be done
        self._started = False

    def begin(self, trial: int) -> None:
        self._why = ""
        if not self._started:     # the trackers and fusion see the target first
            self._started = True
            self._wait(SETTLE_START_S)

    def set_up(self) -> tuple[bool, str]:
        return not self._why, self._why

    def outcome(self) -> tuple[bool, str]:
        return not self._why, self._why


class PathTrackingStage(TrackingStage):
    """tracking_etoh: the ball on the tip. Trial k is leg k of the scenario's path (cycling),
    from where the last leg ended, in a straight line at the path's speed, the tool in the
    home orientation; the first set-up moves the tip to its leg's start."""

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        path = sim.scenario["path"]
        self.waypoints = np.asarray(path["waypoints"], dtype=float)
        self.speed_mps = float(path["speed"])
        self.orientation = sim.tip_solver.fk(sim.controller.q)[:3, :3]
        self._placed = False

    def leg(self, trial: int) -> tuple[np.ndarray, np.ndarray]:
        i = trial % (len(self.waypoints) - 1)
        return self.waypoints[i], self.waypoints[i + 1]

    def begin(self, trial: int) -> None:
        super().begin(trial)
        if not self._placed:
            self._placed = True
            self._move(self._ik(make_transform(self.orientation, self.leg(trial)[0])), max_tip_speed=PLACE_SPEED_MPS)
            self._wait(PATH_SETTLE_S - MOVE_MARGIN_S)

    def end(self, trial: int) -> None:
        sim = self.sim

        def start():
            self._why = ""
            end = self.leg(trial)[1]
            traj = line_trajectory(sim.tip_solver, self.orientation, sim.tip_position(sim.controller.q), end,
                                   self.speed_mps, sim.controller.q)
            if traj is None:
                self._why = f"no IK on the line to {end.tolist()}"
                return None
            sim.command_trajectory(traj)
            until = sim.time + traj.duration + LINE_MARGIN_S
            return lambda: sim.time >= until - 1e-9
        self._queue.append(start)


class ViewpointStage(TrackingStage):
    """tracking_einh: the static bulls-eye. Trial k moves the stereo sensor (placed with the
    mount's design pose, config/workcell.yaml) to viewpoint k (cycling) and holds it there for
    the scenario's ``hold`` s."""

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        self.tool0_T_optical = nominal_calibration().frame("stereo_optical_frame").parent_T_child
        self.tool0 = sim.model_solver("tool0")
        self.viewpoints = [tuple(map(float, v)) for v in sim.scenario["viewpoints"]]
        self.hold_s = float(sim.scenario["hold"])

    def begin(self, trial: int) -> None:
        super().begin(trial)
        sim = self.sim

        def goal() -> Optional[np.ndarray]:
            distance, azimuth, elevation = self.viewpoints[trial % len(self.viewpoints)]
            view = viewpoint_pose(sim.fixed_target_pose, distance, azimuth, elevation)
            q = self.tool0.solve(view @ invert(self.tool0_T_optical), sim.controller.q)
            if q is None:
                self._why = f"no IK for viewpoint {trial % len(self.viewpoints)}"
            return q
        self._queue.append(self._move_action(goal, via_home=True, max_tip_speed=PLACE_SPEED_MPS))
        self._wait(VIEW_SETTLE_S - MOVE_MARGIN_S)

    def end(self, trial: int) -> None:
        self._wait(self.hold_s)


class CornerTrackingStage(TrackingStage):
    """tracking_etoh_corners: the demonstrator holds the ball at each corner in turn; trial k is
    its k-th hold, after the scenario's ``settle`` s of it."""

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        self.settle_s = float(sim.scenario["settle"])

    def begin(self, trial: int) -> None:
        super().begin(trial)
        self._wait_until(lambda: self.sim.demonstrator.pause_window(trial)[0] + self.settle_s)

    def end(self, trial: int) -> None:
        self._wait_until(lambda: self.sim.demonstrator.pause_window(trial)[1])


def line_trajectory(solver: IKSolver, orientation: np.ndarray, start: np.ndarray, end: np.ndarray,
                    speed_mps: float, q_start: np.ndarray, step_m: float = 0.02) -> Optional[Trajectory]:
    """The solver's link along the straight line start -> end (m, world) at ``speed_mps``, in
    ``orientation``: IK every ``step_m`` from ``q_start`` (rad), linear in joint space between;
    None where a point has no IK."""
    n = max(1, int(np.ceil(np.linalg.norm(end - start) / step_m)))
    q = np.asarray(q_start, dtype=float).copy()
    qs, times = [], []
    for k in range(1, n + 1):
        point = start + (end - start) * k / n
        q = solver.solve(make_transform(orientation, point), q)
        if q is None:
            return None
        qs.append(q)
        times.append(np.linalg.norm(point - start) / speed_mps)
    return Trajectory(np.asarray(times), np.asarray(qs))


def viewpoint_pose(world_T_target: np.ndarray, distance_m: float, azimuth_rad: float,
                   elevation_rad: float) -> np.ndarray:
    """world_T_optical of a camera ``distance_m`` from the target along its optical axis, seen
    from ``azimuth``/``elevation`` off the target's normal (the target body's +x)."""
    direction_target = rot_z(azimuth_rad) @ rot_y(-elevation_rad) @ np.array([1.0, 0.0, 0.0])
    direction = world_T_target[:3, :3] @ direction_target
    position = world_T_target[:3, 3] + distance_m * direction
    rot = look_at_rotation(-direction, up=np.array([0.0, 0.0, 1.0]))  # x = optical z
    optical = np.column_stack([-rot[:, 1], -rot[:, 2], rot[:, 0]])    # z forward, x right, y down
    return make_transform(optical, position)


STAGES: dict[str, type] = {"ball": BallStage, "bullseye": StaticStage, "straw": StrawStage, "hand": HandStage}
FOLLOW_STAGES: dict[str, type] = {"follow": FollowStage}
TRACKING_STAGES: dict[str, type] = {"tracking_etoh": PathTrackingStage, "tracking_einh": ViewpointStage,
                                    "tracking_etoh_corners": CornerTrackingStage}


def stage_class(scenario: str) -> type:
    """The :class:`Stage` subclass for a scenario of config/scenarios.yaml (ConfigError if none)."""
    if scenario not in STAGES:
        raise ConfigError(f"scenario: {scenario!r} has no experiment stage (one of {', '.join(STAGES)})")
    return STAGES[scenario]


def make_stage(sim: Simulation) -> Stage:
    """The stage for the simulation's scenario: a servoing experiment's or a tracking one's."""
    if sim.scenario_name in TRACKING_STAGES:
        return TRACKING_STAGES[sim.scenario_name](sim)
    if sim.scenario_name in FOLLOW_STAGES:
        return FOLLOW_STAGES[sim.scenario_name](sim)
    return stage_class(sim.scenario_name)(sim)
