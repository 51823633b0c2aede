"""The segmented replanner: scenario goals, one segment's plan (eq. 1 -> eq. 2 -> timing), and
the parallel planning/execution of Fig. 4 against a kinematic arm."""
import numpy as np
import pytest

from hybrid_vs.arm.trajectory import check_trajectory
from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.planning.replanner import ReplannerConfig, ScenarioGoal, SegmentPlanner, SegmentScheduler

HOME = np.array(load_config("scenarios")["defaults"]["home_q"])
BALL = np.array([0.15, 0.25, 0.55])


def planner(solver, limits, goal="ball"):
    return SegmentPlanner(solver, limits, ReplannerConfig.from_dict(load_config("replanner"), goal))


def test_the_ball_goal_is_the_surface_point_facing_the_tool():
    goal = ScenarioGoal(kind="sphere_surface", radius_m=0.04)
    axis = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    point = goal.touch_point(BALL, axis)
    assert np.linalg.norm(point - BALL) == pytest.approx(0.04)
    assert np.allclose((BALL - point) / 0.04, axis)  # the tool pushes along its axis into the ball
    assert goal.error_m(point, BALL) == pytest.approx(0.0, abs=1e-12)
    assert goal.error_m(BALL - np.array([0.05, 0.0, 0.0]), BALL) == pytest.approx(0.01)


def test_point_goals_add_their_offset():
    goal = ScenarioGoal.from_dict({"kind": "point", "offset_m": [0.0, 0.0, 0.1], "axis": "down"})
    assert np.allclose(goal.touch_point(BALL, [0, 0, -1]), BALL + [0, 0, 0.1])
    assert goal.error_m(BALL + [0, 0, 0.1], BALL) == pytest.approx(0.0, abs=1e-12)


def test_a_goal_that_presses_lies_beyond_the_surface_along_the_tool_axis():
    goal = ScenarioGoal.from_dict({"kind": "point", "press_m": 0.001})
    axis = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    assert np.allclose(goal.segment_point(BALL, axis), BALL + 0.001 * axis)   # the segments press
    assert np.allclose(goal.touch_point(BALL, axis), BALL)      # the velocity servo's deadband is centred on it
    assert goal.error_m(BALL, BALL) == pytest.approx(0.0, abs=1e-12)      # scored on the target itself
    # the smiley's: half of the hold band, so that band is centred on the surface
    spec = load_config("replanner")
    smiley = ReplannerConfig.from_dict(spec, "smiley")
    assert smiley.goal.press_m == pytest.approx(spec["segments"]["hold_m"] / 2)


@pytest.mark.parametrize("bad", [{"kind": "cone"}, {"kind": "sphere_surface"}, {"axis": "up"},
                                 {"tolerance_m": -1}, {"radius": 0.04}, {"press_m": -0.001},
                                 {"kind": "sphere_surface", "radius_m": 0.04, "press_m": 0.001},
                                 {"press_m": 0.001, "touches": False}])
def test_goal_config_is_checked(bad):
    with pytest.raises(ConfigError):
        ScenarioGoal.from_dict(bad)


def test_every_target_of_the_scenarios_has_a_goal():
    spec = load_config("replanner")
    for scen in load_config("scenarios")["scenarios"].values():
        ReplannerConfig.from_dict(spec, scen["target"])  # raises for a missing goal
    with pytest.raises(ConfigError, match="no goal for target"):
        ReplannerConfig.from_dict(spec, "teapot")


def test_one_segment_follows_eq1_and_is_safe(solver, limits):
    p = planner(solver, limits)
    out = p.plan(HOME, BALL, 1.0)
    assert out.status == "planned"
    seg = out.segment
    y0 = solver.fk(HOME)[:3, 3]
    # y* = y0 + 0.8 (s - y0), with s on the ball's surface facing the tool
    assert np.allclose(seg.y_goal, y0 + 0.8 * (seg.goal_point - y0), atol=1e-9)
    assert np.linalg.norm(seg.goal_point - BALL) == pytest.approx(0.04)
    assert abs(seg.axis_goal[2]) < 1e-12 and abs(np.arctan2(seg.axis_goal[1], seg.axis_goal[0])) <= np.pi / 4 + 1e-9
    tip_goal = solver.fk(seg.q_goal)
    assert np.linalg.norm(tip_goal[:3, 3] - seg.y_goal) < 1e-3
    assert tip_goal[:3, 2] @ seg.axis_goal > np.cos(0.02)
    assert np.allclose(seg.trajectory.positions[0], HOME) and np.allclose(seg.trajectory.positions[-1], seg.q_goal)
    check_trajectory(seg.trajectory, limits, lambda q: solver.fk(q)[:3, 3])


def test_iterating_segments_converges_on_a_static_target(solver, limits):
    p = planner(solver, limits)
    q = HOME.copy()
    goal = p.config.goal
    errors = []
    for _ in range(12):
        out = p.plan(q, BALL, 0.0)
        if out.status == "hold":
            break
        assert out.status == "planned"
        q = out.segment.q_goal
        errors.append(goal.error_m(solver.fk(q)[:3, 3], BALL))
    assert 2 <= len(errors) <= 6
    assert errors[-1] < 1e-3
    assert all(b < a for a, b in zip(errors, errors[1:]))


def test_the_straws_segments_end_pressed_on_the_mouth(solver, limits):
    """A tip 1.5 mm in front of the mouth as seen: within hold_m of the mouth, but the smiley's
    segments aim press_m past it, so one more segment brings the tip onto the surface."""
    p = planner(solver, limits, "smiley")
    press, hold = p.config.goal.press_m, p.config.segments.hold_m
    tip = solver.fk(HOME)[:3, 3]
    axis = p.axis_for(tip, tip + np.array([0.05, 0.0, 0.0]), solver.fk(HOME)[:3, 2])
    mouth = tip + 0.0015 * axis
    assert np.linalg.norm(mouth - tip) < hold < np.linalg.norm(mouth + press * axis - tip)
    out = p.plan(HOME, mouth, 0.0)
    assert out.status == "planned", out.detail
    end = solver.fk(out.segment.q_goal)[:3, 3]
    assert float((end - mouth) @ axis) == pytest.approx(press, abs=3e-4)
    assert p.plan(out.segment.q_goal, mouth, 0.0).status == "hold"     # and rests there


def test_a_ball_beside_or_behind_the_tip_is_gone_around_not_through(solver, limits):
    """The tip where it lagged a ball carried up past it (on its underside) or past it (behind
    it): the segments go out and around the ball and come in from its front, and no segment's
    line digs into the ball; a ball in front of the tip is approached straight, as before."""
    from hybrid_vs.planning.approach import chord_dig_m
    p = planner(solver, limits)
    r = p.config.goal.radius_m
    home_tip = solver.fk(HOME)[:3, 3]
    ahead = home_tip + np.array([0.10, 0.0, 0.0])
    straight = p.plan(HOME, ahead, 0.0)
    assert straight.status == "planned"
    to_goal = straight.segment.goal_point - home_tip                       # eq. 1 toward the goal point itself
    assert np.linalg.norm(np.cross(straight.segment.y_goal - home_tip, to_goal)) < 1e-9
    for offset in ([0.0, 0.0, r + 0.001], [-0.015, 0.0, r - 0.003], [-r - 0.001, 0.0, 0.0]):
        start = solver.fk(HOME).copy()
        start[:3, 3] += [0.2, 0.0, 0.0]           # out in the cell, the tool horizontal along +x
        q0 = solver.solve(start, HOME)
        assert q0 is not None
        ball = start[:3, 3] + np.array(offset)    # the tip under it, under its front, behind it
        q, dug, segments = q0, [], 0
        for _ in range(8):
            out = p.plan(q, ball, 0.0)
            if out.status == "hold":
                break
            assert out.status == "planned", out.detail
            start, end = solver.fk(q)[:3, 3], solver.fk(out.segment.q_goal)[:3, 3]
            dug.append(chord_dig_m(start, end, ball, r))
            q, segments = out.segment.q_goal, segments + 1
        tip = solver.fk(q)[:3, 3]
        axis = p.axis_for(tip, ball, solver.fk(q)[:3, 2])
        assert p.plan(q, ball, 0.0).status == "hold", offset        # it arrived ...
        assert np.linalg.norm(tip - p.config.goal.touch_point(ball, axis)) < p.config.segments.hold_m
        assert segments >= 2 and max(dug) < 2e-3, (offset, dug)    # ... around, never through


def test_eq2_trapped_on_its_way_is_started_again_from_the_closed_form_ik(solver, limits):
    """From the arm turned half round on its base, eq. 2's local search from the start ends far
    from y*; the planner starts it again from the closed-form IK's nearest solution, which
    reaches y* (that segment is then judged on its own: here its joint-space line would leave
    the workcell)."""
    from hybrid_vs.planning.eq2 import solve_eq2
    p = planner(solver, limits)
    q0 = HOME + np.array([np.pi, 0.0, 0.0, 0.0, 0.0, 0.0])
    ball = np.array([0.30, 0.0, 0.6])
    tip = solver.fk(q0)[:3, 3]
    axis = p.axis_for(tip, ball, solver.fk(q0)[:3, 2])
    y_goal = p.config.goal.touch_point(ball, axis)
    y_goal = tip + 0.8 * (y_goal - tip)                      # eq. 1, far from the goal
    trapped = solve_eq2(solver, y_goal, axis, q0, limits.lower, limits.upper, p.config.eq2)
    assert trapped.position_error_m > p.config.segments.max_goal_error_m
    out = p.plan(q0, ball, 0.0)
    assert "out of reach" not in out.detail, out.detail


def test_an_unreachable_target_is_reported_not_planned(solver, limits):
    out = planner(solver, limits).plan(HOME, np.array([0.9, 0.9, 0.25]), 0.0)
    assert out.status == "unreachable" and "out of reach" in out.detail


class KinematicArm:
    """Executes a segment exactly: at its end the arm is at q*."""

    def __init__(self, q):
        self.q = q.copy()
        self.segment, self.start = None, 0.0

    def command(self, seg, now):
        self.segment, self.start = seg, now

    def at(self, now):
        if self.segment is not None:
            self.q = self.segment.trajectory.sample(now - self.start)[0]
        return self.q


def test_the_next_segment_is_planned_while_the_current_one_executes(solver, limits):
    sched = SegmentScheduler(planner(solver, limits))
    arm = KinematicArm(HOME)
    assert sched.tick(0.0, arm.at(0.0), None) is None and "holding" in sched.status.state
    seg0 = sched.tick(0.0, arm.at(0.0), (0.0, BALL))
    assert seg0 is not None and seg0.index == 0
    arm.command(seg0, 0.0)
    # Planned already, from segment 0's expected end state, before segment 0 has run.
    assert sched.next.status == "planned" and np.allclose(sched.next.q_start, seg0.q_goal)
    t = 0.5 * seg0.duration_s
    assert sched.tick(t, arm.at(t), (0.0, BALL)) is None
    # A newer estimate during execution re-plans the next segment.
    moved = BALL + np.array([0.0, 0.02, 0.0])
    assert sched.tick(t, arm.at(t), (t, moved)) is None
    assert sched.next.target_stamp_s == t and np.allclose(sched.next.q_start, seg0.q_goal)
    end = seg0.duration_s
    seg1 = sched.tick(end, arm.at(end), (t, moved))
    assert seg1 is not None and seg1.index == 1 and np.allclose(seg1.q_start, seg0.q_goal)


def test_the_scheduler_converges_and_then_holds(solver, limits):
    p = planner(solver, limits)
    sched = SegmentScheduler(p)
    arm = KinematicArm(HOME)
    now, sent = 0.0, 0
    while now < 20.0:
        seg = sched.tick(now, arm.at(now), (0.0, BALL))
        if seg is not None:
            arm.command(seg, now)
            sent += 1
        now += 0.02
    assert p.config.goal.error_m(solver.fk(arm.q)[:3, 3], BALL) < 1e-3
    assert sched.status.state == "hold" and sched.status.segments_sent == sent <= 6


def test_a_segment_that_never_executes_is_replanned_from_the_measured_state(solver, limits):
    sched = SegmentScheduler(planner(solver, limits))
    seg0 = sched.tick(0.0, HOME, (0.0, BALL))
    assert seg0 is not None
    # The driver refused it: the arm stays at HOME.
    overrun = seg0.duration_s + sched.params.overrun_s + 0.1
    seg1 = sched.tick(overrun, HOME, (0.0, BALL))
    assert sched.status.segments_lost == 1
    assert seg1 is not None and np.allclose(seg1.q_start, HOME)


def test_a_refused_segment_is_replanned_after_a_growing_backoff(solver, limits):
    sched = SegmentScheduler(planner(solver, limits))
    p = sched.params
    now, refused_at, waits = 0.0, None, []
    while len(waits) < 6:   # the controller refuses every segment
        seg = sched.tick(now, HOME, (0.0, BALL))
        if seg is not None:
            assert np.allclose(seg.q_start, HOME)
            if refused_at is not None:
                waits.append(now - refused_at)
            sched.refused(seg.index, "its start is off the reference", now)
            refused_at = now
        elif refused_at is not None:
            assert sched.status.state == "waiting after a refused segment"
        now += 0.01
        assert now < 10.0
    expected = [min(p.refusal_backoff_s * 2 ** k, p.overrun_s) for k in range(6)]
    assert expected[0] > 0.0 and expected[-1] == p.overrun_s
    assert waits == pytest.approx(expected, abs=0.011)
    assert sched.status.segments_refused == sched.status.refused_in_a_row == 7
    # a segment that is taken and arrives ends the streak
    arm = KinematicArm(HOME)
    now += p.overrun_s
    seg = sched.tick(now, arm.at(now), (0.0, BALL))
    assert seg is not None
    arm.command(seg, now)
    end = now + seg.duration_s + 0.01
    sched.tick(end, arm.at(end), (0.0, BALL))
    assert sched.status.refused_in_a_row == 0
    # and after a reset (someone else moved the arm) the next segment goes at once
    sched.refused(seg.index, "aborted", end)
    sched.reset()
    assert sched.status.refused_in_a_row == 0 and sched.tick(end, arm.at(end), (0.0, BALL)) is not None


@pytest.mark.parametrize("axis", [[1.0, 0.0, 0.0], [np.cos(0.7), np.sin(0.7), 0.0], [0.0, 0.0, -1.0]])
def test_goal_pose_points_its_z_along_the_axis(axis):
    from hybrid_vs.planning.replanner import goal_pose
    pose = goal_pose(BALL, np.array(axis))
    R = pose[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(R[:, 2], axis) and np.allclose(pose[:3, 3], BALL)


def _losing_the_target_mid_segment(solver, limits):
    """A scheduler and a simulated controller 40 % into the first segment toward BALL; returns
    (scheduler, controller, segment 0, now s, step s)."""
    from hybrid_vs.sim.arm_controller import ArmController
    sched = SegmentScheduler(planner(solver, limits))
    arm = ArmController(limits, lambda q: solver.fk(q)[:3, 3], HOME)
    seg0 = sched.tick(0.0, arm.q, (0.0, BALL))
    arm.command_trajectory(seg0.trajectory, 0.0)
    now, dt = 0.0, 0.004
    while now < 0.4 * seg0.duration_s:
        now += dt
        arm.step(now, dt)
    return sched, arm, seg0, now, dt


def test_losing_the_target_mid_segment_stops_the_arm_within_the_limits(solver, limits):
    sched, arm, seg0, now, dt = _losing_the_target_mid_segment(solver, limits)
    moving = float(np.max(np.abs(arm.qd)))
    assert moving > 0.05
    stop = sched.tick(now, arm.q, None)
    assert stop is not None and stop.kind == "stop" and sched.status.stops == 1
    arm.command_trajectory(stop.trajectory, now)  # the controller's checks accept it
    end = now + stop.duration_s + 0.2
    while now < end:
        now += dt
        arm.step(now, dt)
        assert sched.tick(now, arm.q, None) is None  # no second stop, no new segment
    assert np.allclose(arm.qd, 0.0, atol=1e-6)
    assert not arm.refusals
    # Far less than the rest of segment 0's path was travelled.
    assert np.linalg.norm(solver.fk(arm.q)[:3, 3] - solver.fk(seg0.q_goal)[:3, 3]) > 0.05
    # With the target back, the servo goes on from where the arm stopped.
    seg1 = sched.tick(now, arm.q, (now, BALL))
    assert seg1 is not None and seg1.kind == "segment" and np.allclose(seg1.q_start, arm.q)


def test_after_a_stop_the_next_segment_starts_at_the_reference_not_at_lagging_joints(solver, limits):
    """The measured joints lag the controller's reference (the real arm tracks it late, and the
    joint states come late): resting after a stop, a segment planned from them would start away
    from the reference, and the controller would refuse it."""
    sched, arm, _seg0, now, dt = _losing_the_target_mid_segment(solver, limits)
    stop = sched.tick(now, arm.q, None)
    arm.command_trajectory(stop.trajectory, now)
    end = now + stop.duration_s
    while now < end:
        now += dt
        arm.step(now, dt)
    assert np.allclose(arm.q, stop.q_goal, atol=1e-9)    # the controller ends the stop at its q_goal
    lagging = arm.q - np.array([0.012, -0.008, 0.01, 0.0, 0.0, 0.0])
    seg1 = sched.tick(now, lagging, (now, BALL))
    assert seg1 is not None and np.allclose(seg1.q_start, stop.q_goal)
    arm.command_trajectory(seg1.trajectory, now)          # accepted: it starts where the arm is
    assert not arm.refusals
    # Joints far from where the last motion ended: someone else moved the arm; start from them.
    sched2 = SegmentScheduler(planner(solver, limits))
    sched2.rest_reference = stop.q_goal.copy()
    moved = stop.q_goal + 0.2
    seg = sched2.tick(now, moved, (now, BALL))
    assert seg is not None and np.allclose(seg.q_start, moved)
    sched2.reset()
    assert sched2.rest_reference is None
