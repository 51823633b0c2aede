"""Time parametrisation of a segment: every joint limit and the TCP speed limit hold along the
trajectory as the controller samples it; the tighter the limit, the longer the segment."""
import dataclasses

import numpy as np
import pytest

from hybrid_vs.arm.trajectory import ArmLimits, check_trajectory
from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.planning.timing import TimingParams, path_limits, time_line

HOME = np.array(load_config("scenarios")["defaults"]["home_q"])


def limits(tcp=0.25, velocity=None):
    lim = ArmLimits.from_config(tcp)
    return lim if velocity is None else dataclasses.replace(lim, velocity=np.asarray(velocity))


def tips_of(solver):
    return lambda qs: solver.fk_batch(qs)[:, :3, 3]


def sampled(traj, dt=0.002):
    ts = np.arange(0.0, traj.duration + dt, dt)
    qs, qds = zip(*(traj.sample(min(t, traj.duration)) for t in ts))
    return ts, np.array(qs), np.array(qds)


MOVES = [np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2]), np.array([0.02, 0.0, -0.01, 0.0, 0.0, 0.01]),
         np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.2]), np.array([-0.6, 0.3, -0.4, 0.2, 0.1, 0.0])]


@pytest.mark.parametrize("dq", MOVES)
def test_every_limit_holds_along_the_trajectory(solver, dq):
    lim = limits()
    traj = time_line(HOME, HOME + dq, lim, tips_of(solver))
    assert np.allclose(traj.positions[0], HOME) and np.allclose(traj.positions[-1], HOME + dq)
    assert np.allclose(traj.velocities[[0, -1]], 0.0) and np.allclose(traj.accelerations[[0, -1]], 0.0)
    ts, qs, qds = sampled(traj)
    dt = ts[1] - ts[0]
    assert np.all(np.abs(qds) <= lim.velocity * 0.9 * 1.01)
    qdds = np.diff(qds, axis=0) / dt
    assert np.all(np.abs(qdds) <= lim.acceleration * 0.9 * 1.05)
    tip_speed = np.linalg.norm(np.diff(tips_of(solver)(qs), axis=0), axis=1) / dt
    assert tip_speed.max() <= lim.tcp_speed_limit * 1.0
    # The path stays on the joint-space line between the two goals.
    s = (qs - HOME) @ dq / (dq @ dq)
    assert np.allclose(qs, HOME + s[:, None] * dq, atol=1e-6)
    # And the bridge's own safety checks accept it.
    check_trajectory(traj, lim, lambda q: solver.fk(q)[:3, 3])


def test_the_tcp_limit_binds_for_a_big_move_and_scales_the_duration(solver):
    dq = MOVES[0]
    fast = time_line(HOME, HOME + dq, limits(tcp=0.5), tips_of(solver))
    slow = time_line(HOME, HOME + dq, limits(tcp=0.1), tips_of(solver))
    assert path_limits(HOME, HOME + dq, limits(tcp=0.1), tips_of(solver), TimingParams()).binding == "tcp speed"
    assert slow.duration > 2.0 * fast.duration


def test_the_joint_velocity_limit_binds_for_a_wrist_turn(solver):
    dq = MOVES[2]  # wrist 3 only: the tip barely moves
    lim = limits(velocity=[2.0, 2.0, 3.0, 3.0, 3.0, 0.5])
    bounds = path_limits(HOME, HOME + dq, lim, tips_of(solver), TimingParams())
    assert bounds.binding == "joint velocity"
    traj = time_line(HOME, HOME + dq, lim, tips_of(solver))
    assert np.abs(traj.velocities[:, 5]).max() <= 0.5 * 0.9 + 1e-9
    assert traj.duration >= 1.2 / 0.45


def test_longer_moves_get_more_waypoints(solver):
    short = time_line(HOME, HOME + MOVES[1], limits(), tips_of(solver))
    long = time_line(HOME, HOME + MOVES[0], limits(), tips_of(solver))
    assert len(long.times) > len(short.times) >= 2
    assert np.max(np.diff(long.times)) <= TimingParams().waypoint_dt_s + 1e-9


def test_no_motion_gives_no_trajectory(solver):
    assert time_line(HOME, HOME, limits(), tips_of(solver)) is None


def test_params_are_checked():
    assert TimingParams.from_dict({"limit_fraction": 0.5}).limit_fraction == 0.5
    for bad in ({"limit_fraction": 1.5}, {"jerk": [1, 2]}, {"jerk": [0, 1, 1, 1, 1, 1]}, {"bogus": 1}):
        with pytest.raises(ConfigError):
            TimingParams.from_dict(bad)


def test_a_stop_decelerates_within_the_limits_and_ends_at_rest(solver):
    from hybrid_vs.planning.timing import stop_trajectory
    lim = limits()
    qd = np.array([0.4, -0.3, 0.5, 0.2, -0.1, 0.3])
    stop = stop_trajectory(HOME, qd, lim)
    ts, qs, qds = sampled(stop)
    assert np.allclose(qds[0], qd) and np.allclose(qds[-1], 0.0, atol=1e-9)
    qdds = np.diff(qds, axis=0) / (ts[1] - ts[0])
    assert np.all(np.abs(qdds) <= lim.acceleration * 0.5 * 0.9 * 1.01)
    # speeds only fall: each joint's speed is monotone
    assert np.all(np.diff(np.abs(qds), axis=0) <= 1e-9)
    assert stop_trajectory(HOME, np.zeros(6), lim) is None
