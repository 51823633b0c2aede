"""The final approach's velocity servo: damped least squares, the limits, halting, the jerk
limiter, and closing on a goal against a kinematic arm that integrates its commands."""
import math

import numpy as np
import pytest

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.planning.replanner import ReplannerConfig, SegmentPlanner
from hybrid_vs.planning.velocity import (
    JerkLimiter,
    VelocityServo,
    VelocityServoParams,
    approach_capped,
    closing_limit,
    damped_least_squares,
    joint_limit_scale,
)

HOME = np.array(load_config("scenarios")["defaults"]["home_q"])
DT = 0.008


def servo(solver, limits, goal="ball", approach=False, **params):
    cfg = ReplannerConfig.from_dict(load_config("replanner"), goal)
    planner = SegmentPlanner(solver, limits, cfg)
    spec = {**load_config("velocity_servo")["servo"], **params}
    clearance = (cfg.segments.approach_clearance_m, cfg.segments.approach_margin_m) if approach else (0.0, 0.0)
    return VelocityServo(solver, limits, cfg.goal, planner.axis_for, VelocityServoParams.from_dict(spec), DT,
                         *clearance)


def on_the_axis(vs, solver, distance_m):
    """The point ``distance_m`` (m) from HOME's tip along eq. 1's axis a* toward it, and a*."""
    pose = solver.fk(HOME)
    tip = pose[:3, 3]
    target = tip + distance_m * pose[:3, 2]
    for _ in range(5):
        axis = vs.axis_for(tip, target, pose[:3, 2])
        target = tip + distance_m * axis
    return target, axis


def running_at(vs, solver, twist_mps):
    """Start the servo with the arm at HOME moving its tip at ``twist_mps`` (m/s, world)."""
    jac = solver.pose_and_jacobian(HOME)[1]
    vs.start(np.linalg.lstsq(jac, np.concatenate([twist_mps, np.zeros(3)]), rcond=None)[0])


def run(vs, q, target, seconds, velocity=None, target_at=None):
    """Integrate the commands on a perfect arm; the tip positions and the commands."""
    tips, commands = [], []
    for k in range(int(round(seconds / DT))):
        t = k * DT
        where = target if target_at is None else target_at(t)
        cmd = vs.update(t, q, t, (t, where), velocity)
        q = q + cmd.qd * DT
        tips.append(vs.solver.fk(q)[:3, 3])
        commands.append(cmd)
    return q, np.array(tips), commands


def test_the_config_is_checked():
    spec = load_config("velocity_servo")["servo"]
    VelocityServoParams.from_dict(spec)
    with pytest.raises(ConfigError, match="gain_per_s"):
        VelocityServoParams.from_dict({**spec, "gain_per_s": -1.0})
    with pytest.raises(ConfigError, match="condition_halt"):
        VelocityServoParams.from_dict({**spec, "condition_halt": 10.0, "condition_slowdown": 20.0})
    with pytest.raises(ConfigError, match="bogus"):
        VelocityServoParams.from_dict({**spec, "bogus": 1})
    with pytest.raises(ConfigError, match="ball_rest_m"):
        VelocityServoParams.from_dict({**spec, "ball_rest_m": spec["deadband_m"] + 0.001})


def test_dls_inverts_a_well_conditioned_jacobian_and_damps_a_singular_one(solver):
    params = VelocityServoParams()
    _, jac = solver.pose_and_jacobian(HOME)
    twist = np.array([0.05, -0.02, 0.01, 0.0, 0.0, 0.0])
    result = damped_least_squares(jac, twist, params)
    assert result.scale == 1.0 and result.condition < params.condition_slowdown
    np.testing.assert_allclose(jac @ result.qd, twist, atol=1e-9)
    # a rank-deficient Jacobian: no blow-up, and the command halts
    singular = jac.copy()
    singular[:, 5] = singular[:, 3]
    damped = damped_least_squares(singular, twist, params)
    assert np.all(np.isfinite(damped.qd)) and damped.scale == 0.0 and np.allclose(damped.qd, 0.0)


def test_the_singularity_scale_falls_linearly_between_the_thresholds():
    params = VelocityServoParams(condition_slowdown=10.0, condition_halt=20.0, singular_value_threshold=1e-6)
    jac = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1.0 / 15.0])   # condition number 15
    result = damped_least_squares(jac, np.ones(6), params)
    assert result.condition == pytest.approx(15.0)
    assert result.scale == pytest.approx(0.5)


def test_a_joint_near_its_limit_slows_only_toward_it(limits):
    q = HOME.copy()
    q[2] = limits.upper[2] - 0.05
    toward = np.zeros(6)
    toward[2] = 1.0
    assert joint_limit_scale(q, toward, limits, 0.1) == pytest.approx(0.5)
    assert joint_limit_scale(q, -toward, limits, 0.1) == 1.0
    q[2] = limits.upper[2]
    assert joint_limit_scale(q, toward, limits, 0.1) == 0.0


def test_the_jerk_limiter_keeps_acceleration_and_jerk():
    limiter = JerkLimiter(DT, np.full(6, 2.0), np.full(6, 3.0), np.full(6, 30.0))
    wanted = np.array([1.0, -0.5, 0.0, 0.0, 0.2, 0.0])
    v, a_prev = [np.zeros(6)], np.zeros(6)
    for _ in range(300):
        v.append(limiter.step(wanted))
    v = np.array(v)
    acc = np.diff(v, axis=0) / DT
    jerk = np.diff(acc, axis=0) / DT
    assert np.max(np.abs(acc)) <= 3.0 + 1e-6
    assert np.max(np.abs(jerk)) <= 30.0 + 1e-3
    np.testing.assert_allclose(v[-1], wanted, atol=1e-9)
    assert np.all(a_prev == 0.0)


def test_it_closes_on_a_static_goal_within_the_tcp_limit(solver, limits):
    vs = servo(solver, limits)
    start_tip = solver.fk(HOME)[:3, 3]
    ball = start_tip + np.array([0.18, 0.05, -0.04])
    q, tips, commands = run(vs, HOME.copy(), ball, 4.0)
    speeds = np.linalg.norm(np.diff(tips, axis=0), axis=1) / DT
    assert speeds.max() <= limits.tcp_speed_limit + 1e-6
    final = vs.goal.error_m(tips[-1], ball)
    assert final < 0.003
    assert commands[-1].halt == "" and np.allclose(commands[-1].qd, 0.0)   # in the deadband, at rest
    assert vs.in_deadband


@pytest.mark.parametrize("approach", [True, False])
def test_from_behind_a_ball_it_goes_round_it_as_the_segments_do(solver, limits, approach):
    vs = servo(solver, limits, approach=approach)
    pose = solver.fk(HOME)
    tip = pose[:3, 3]
    ball = tip + np.array([0.06, 0.02, 0.0])
    axis = vs.axis_for(tip, ball, pose[:3, 2])
    ball = tip - 0.06 * axis                   # the tip behind the ball: its front faces away
    _, tips, _ = run(vs, HOME.copy(), ball, 6.0)
    inside = vs.goal.radius_m - np.linalg.norm(tips - ball, axis=1)
    error = vs.goal.error_m(tips[-1], ball)
    if approach:
        assert inside.max() < 0.0015           # never more than the margin (and a step) into it
        assert error < 0.003
    else:   # straight at the front point: the closing cap stops it cutting through the ball, so it
        # scrapes over it (within 0.5 mm of its surface, or deeper) or never gets there
        assert inside.max() < 0.005
        assert inside.max() > -0.0005 or error > 0.003


def test_it_halts_on_stale_joint_states_and_stale_targets(solver, limits):
    vs = servo(solver, limits)
    ball = solver.fk(HOME)[:3, 3] + np.array([0.2, 0.0, 0.0])
    q = HOME.copy()
    for k in range(100):                       # get moving
        q = q + vs.update(k * DT, q, k * DT, (k * DT, ball)).qd * DT
    moving = np.abs(vs.limiter.velocity).max()
    assert moving > 0.05
    now = 100 * DT
    stale_js = vs.update(now, q, now - 1.0, (now, ball))
    assert "joint states" in stale_js.halt
    vs.limiter.reset(np.full(6, 0.1))
    stale_target = vs.update(now, q, now, (now - 5.0, ball))
    assert "target" in stale_target.halt
    # the halt is a deceleration to zero (a stream of commands), never a jump
    vs.limiter.reset(np.full(6, 0.3))
    last = vs.update(now, q, now, None)
    assert last.halt == "no target" and 0.0 < np.abs(last.qd).max() < 0.3
    for _ in range(200):
        last = vs.update(now, q, now, None)
    assert np.allclose(last.qd, 0.0)


def test_feed_forward_cuts_the_lag_behind_a_moving_goal(solver, limits):
    start = solver.fk(HOME)[:3, 3] + np.array([0.2, 0.0, 0.0])
    velocity = np.array([0.0, 0.08, 0.0])

    def target_at(t):
        return start + velocity * t

    errors = {}
    for name, ff in (("p_only", None), ("feed_forward", velocity)):
        vs = servo(solver, limits, goal="bullseye")      # a point goal: it moves as the target does
        _, tips, commands = run(vs, HOME.copy(), None, 3.0, velocity=ff, target_at=target_at)
        errors[name] = float(np.linalg.norm(tips[-1] - commands[-1].goal_world))
    # a P controller alone trails by speed / gain (27 mm); the feed-forward leaves the jerk
    # limiter's lag and the turning axis's (9 mm)
    assert errors["p_only"] > 0.08 / 3.0 * 0.9
    assert errors["feed_forward"] < 0.01
    assert errors["p_only"] > 2.5 * errors["feed_forward"]


def test_feed_forward_never_pushes_along_the_axis(solver, limits):
    vs = servo(solver, limits)
    ball = solver.fk(HOME)[:3, 3] + np.array([0.1, 0.0, 0.0])
    pose = solver.fk(HOME)
    axis = vs.axis_for(pose[:3, 3], ball, pose[:3, 2])
    # the ball "runs away" along the axis at 0.2 m/s (a pushed ball): no extra advance
    away = vs.update(0.0, HOME, 0.0, (0.0, ball), 0.2 * axis)
    vs2 = servo(solver, limits)
    still = vs2.update(0.0, HOME, 0.0, (0.0, ball), None)
    assert math.isclose(float(np.linalg.norm(away.qd)), float(np.linalg.norm(still.qd)), rel_tol=1e-6)


def test_no_command_exceeds_the_tcp_cap_when_the_goal_jumps_about(solver, limits):
    """ruckig moves each joint on its own profile; between two commands within the TCP cap the
    mix may exceed it, and what is sent is scaled back."""
    vs = servo(solver, limits)
    start = solver.fk(HOME)[:3, 3]
    spots = [start + np.array(d) for d in ([0.25, 0.0, 0.0], [0.0, 0.25, -0.1], [0.2, -0.2, 0.1], [0.0, 0.0, -0.2])]
    q = HOME.copy()
    cap = vs.params.speed_fraction * limits.tcp_speed_limit
    worst = 0.0
    for k in range(int(4.0 / DT)):
        t = k * DT
        target = spots[int(t / 0.5) % len(spots)]
        cmd = vs.update(t, q, t, (t, target), np.array([0.2, 0.0, 0.0]))   # moving: the fast gain
        worst = max(worst, float(np.linalg.norm(solver.pose_and_jacobian(q)[1][:3] @ cmd.qd)))
        q = q + cmd.qd * DT
    assert cap * 0.9 < worst <= cap + 1e-9


def test_the_closing_cap_limits_only_the_part_toward_the_ball():
    tip, centre = np.zeros(3), np.array([0.05, 0.0, 0.0])            # 10 mm off a 40 mm ball
    normal, cap = closing_limit(tip, centre, 0.04, 3.0)
    assert np.allclose(normal, [1.0, 0.0, 0.0]) and math.isclose(cap, 0.03)
    fast = approach_capped(np.array([0.12, 0.05, -0.02]), normal, cap)
    assert np.allclose(fast, [0.03, 0.05, -0.02])                      # along the surface: untouched
    away = np.array([-0.2, 0.1, 0.0])
    assert np.array_equal(approach_capped(away, normal, cap), away)
    _, inside = closing_limit(np.array([0.015, 0.0, 0.0]), centre, 0.04, 3.0)
    assert inside == 0.0                                              # inside it: no closing at all


def test_what_is_sent_never_closes_on_the_ball_faster_than_the_cap(solver, limits):
    """The arm runs at the ball at 60 mm/s, 10 mm off its surface, as the ball, carried across
    the tool axis, comes to rest (the moving gain and the feed-forward still act). The arm lags
    its command (at this pose 60 mm/s of the tip are over 0.4 rad/s of the base and the wrist,
    and the jerk limiter moves every joint together), so capping what it is asked is not enough:
    what is sent closes on the surface no faster than the gain x the gap either, and the tip
    stops at the ball instead of running on into it."""
    vs = servo(solver, limits)
    ball, axis = on_the_axis(vs, solver, vs.goal.radius_m + 0.01)   # 10 mm off its surface
    across = np.cross(axis, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    running_at(vs, solver, 0.06 * axis)
    q, deepest = HOME.copy(), -1.0
    for k in range(int(2.0 / DT)):
        t = k * DT
        tip_now = solver.fk(q)[:3, 3]
        cmd = vs.update(t, q, t, (t, ball), 0.15 * across if t < 0.3 else None)
        normal, cap = closing_limit(tip_now, ball, vs.goal.radius_m, vs.params.gain_per_s)
        assert float((solver.pose_and_jacobian(q)[1][:3] @ cmd.qd) @ normal) <= cap + 1e-9
        q = q + cmd.qd * DT
        deepest = max(deepest, vs.goal.radius_m - float(np.linalg.norm(solver.fk(q)[:3, 3] - ball)))
    assert deepest < 0.001
    assert vs.goal.error_m(solver.fk(q)[:3, 3], ball) < 0.004          # and it still gets there


@pytest.mark.parametrize("told_where_seen", [True, False])
def test_it_closes_on_where_the_ball_was_last_seen_when_the_prediction_runs_on(solver, limits, told_where_seen):
    """A carried ball has stopped 10 mm off the tip's surface point, but for 0.3 s the prediction
    runs on 11 mm deeper (the predictor still sees motion in its window). Capped on the nearer of
    the two, the tip closes on the ball where it was seen and stops at it; on the prediction
    alone it runs a few millimetres into the ball."""
    vs = servo(solver, limits)
    ball, axis = on_the_axis(vs, solver, vs.goal.radius_m + 0.01)
    running_at(vs, solver, 0.06 * axis)
    q, deepest = HOME.copy(), -1.0
    for k in range(int(1.5 / DT)):
        t = k * DT
        predicted = ball + 0.011 * axis if t < 0.3 else ball
        cmd = vs.update(t, q, t, (t, predicted), 0.1 * axis if t < 0.3 else None,
                        ball if told_where_seen else None)
        q = q + cmd.qd * DT
        deepest = max(deepest, vs.goal.radius_m - float(np.linalg.norm(solver.fk(q)[:3, 3] - ball)))
    if told_where_seen:
        assert deepest < 0.001
        assert vs.goal.error_m(solver.fk(q)[:3, 3], ball) < 0.004
    else:
        assert deepest > 0.002                 # (2.7 mm here)


@pytest.mark.parametrize("goal", ["smiley", "bullseye"])
def test_a_goal_that_presses_comes_to_rest_where_the_segments_aim_not_at_the_deadbands_edge(solver, limits, goal):
    """The tip comes along the axis and rests on entering the deadband. For the straw's mouth
    (press_m > 0) the band's near edge is put at the segments' aim, press_m beyond the seen
    surface, so the tip rests there, as a segment would bring it; the bulls-eye (no press) rests
    at the deadband's edge in front of its point."""
    vs = servo(solver, limits, goal=goal)
    target, axis = on_the_axis(vs, solver, 0.03)
    q, tips, commands = run(vs, HOME.copy(), target, 3.0)
    assert vs.in_deadband and np.allclose(commands[-1].qd, 0.0)
    short = float((vs.goal.touch_point(target, axis) - tips[-1]) @ axis)   # in front of the surface (m)
    if goal == "smiley":
        assert vs.goal.press_m > 0.0
        assert abs(short + vs.goal.press_m) < 0.0005       # press_m beyond the surface, as the segments aim
    else:
        assert short > vs.params.deadband_m - 0.0005


@pytest.mark.parametrize("rest_m", [0.0025, 0.001])
def test_at_a_ball_the_tip_rests_ball_rest_m_in_front_of_its_surface(solver, limits, rest_m):
    """Coming along the axis, the tip rests where it enters the deadband; for a ball it touches
    that edge lies ``ball_rest_m`` in front of the seen surface (the halt carries it on a few
    tenths of a millimetre)."""
    vs = servo(solver, limits, deadband_m=0.0025, ball_rest_m=rest_m)
    ball, axis = on_the_axis(vs, solver, 0.08)
    q, tips, commands = run(vs, HOME.copy(), ball, 3.0)
    assert vs.in_deadband and np.allclose(commands[-1].qd, 0.0)
    short = float(np.linalg.norm(tips[-1] - ball)) - vs.goal.radius_m   # outside the surface (m)
    assert -0.0006 < short - rest_m < 0.0001
