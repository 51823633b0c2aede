"""Eq. 2: the weighted joint goal, and its weights steering the IK."""
import numpy as np
import pytest

from hybrid_vs.config import load_config
from hybrid_vs.kinematics import load_ur_model
from hybrid_vs.planning.eq2 import Eq2Weights, solve_eq2

UR = load_ur_model()
HOME = np.array(load_config("scenarios")["defaults"]["home_q"])


def goal_near_home(solver, dxyz, yaw=0.0):
    home = solver.fk(HOME)
    y = home[:3, 3] + np.asarray(dxyz)
    a = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    return y, a


def test_reaches_a_reachable_goal(solver):
    y, a = goal_near_home(solver, [0.10, 0.05, -0.05], yaw=0.3)
    res = solve_eq2(solver, y, a, HOME, UR.lower, UR.upper)
    assert res.position_error_m < 1e-3 and res.axis_error_rad < 1e-2
    assert np.all(res.q >= UR.lower) and np.all(res.q <= UR.upper)


def test_joint_weight_steers_the_solution(solver):
    y, a = goal_near_home(solver, [0.05, 0.10, 0.0], yaw=0.2)
    free = solve_eq2(solver, y, a, HOME, UR.lower, UR.upper)
    # wrist 3 turns the tool about its own axis, which eq. 2 leaves free: the joint cost keeps it
    # at the seed (this is why weighting it cannot steer anything)
    assert free.q[5] == pytest.approx(HOME[5], abs=1e-9)
    heavy = Eq2Weights(c=(50.0, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2))  # make the shoulder pan expensive to move
    steered = solve_eq2(solver, y, a, HOME, UR.lower, UR.upper, heavy)
    assert abs(steered.q[0] - HOME[0]) < 0.7 * abs(free.q[0] - HOME[0])
    assert steered.position_error_m < 5e-3


def test_position_weight_trades_against_the_axis(solver):
    y, a = goal_near_home(solver, [0.05, 0.0, 0.0], yaw=0.6)
    pos_first = solve_eq2(solver, y, a, HOME, UR.lower, UR.upper, Eq2Weights(w1=(1e6,) * 3, w2=(1e-2,) * 3))
    assert pos_first.position_error_m < 1e-3


def test_stays_within_tight_limits(solver):
    lower = HOME - 0.05
    upper = HOME + 0.05
    y, a = goal_near_home(solver, [0.3, 0.3, 0.2])
    res = solve_eq2(solver, y, a, HOME, lower, upper)
    assert np.all(res.q >= lower - 1e-12) and np.all(res.q <= upper + 1e-12)
    assert res.position_error_m > 0.05  # unreachable within those limits: the best it can do


def test_weights_from_config_are_checked():
    from hybrid_vs.config import ConfigError
    with pytest.raises(ConfigError, match="c"):
        Eq2Weights.from_dict({"c": [1.0] * 5})
    with pytest.raises(ConfigError, match=">= 0"):
        Eq2Weights.from_dict({"w1": [1.0, -1.0, 1.0]})
    assert Eq2Weights.from_dict({"w2": [1.0, 2.0, 3.0]}).w2 == (1.0, 2.0, 3.0)
