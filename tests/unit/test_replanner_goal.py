"""Eq. 1 and the goal constraints of the segmented replanner."""
import math

import numpy as np
import pytest

from hybrid_vs.config import ConfigError
from hybrid_vs.planning.eq1 import GoalParams, discount, goal_position, goal_yaw, tool_axis

P = GoalParams.from_dict({})


def test_eq1_moves_alpha_of_the_way():
    y0 = np.array([0.0, 0.0, 0.5])
    s = np.array([0.2, 0.1, 0.6])
    np.testing.assert_allclose(goal_position(y0, s, P), y0 + 0.8 * (s - y0))


def test_alpha_switches_to_one_within_2_cm():
    assert discount(0.0199, P) == 1.0 and discount(0.0201, P) == 0.8
    y0 = np.array([0.1, 0.1, 0.5])
    s = y0 + np.array([0.01, 0.01, 0.0])
    np.testing.assert_allclose(goal_position(y0, s, P), s)


def test_iterating_eq1_converges_to_the_target():
    y = np.array([-0.3, 0.2, 0.4])
    s = np.array([0.3, -0.1, 0.7])
    for _ in range(30):
        y = goal_position(y, s, P)
    np.testing.assert_allclose(y, s, atol=1e-12)


def test_goal_is_clamped_to_the_bounds():
    goal = goal_position(np.array([0.8, 0.0, 0.3]), np.array([1.5, -2.0, 0.0]), P)
    assert np.all(goal >= np.array(P.bounds_lower)) and np.all(goal <= np.array(P.bounds_upper))
    assert goal[0] == pytest.approx(0.9) and goal[1] == pytest.approx(-0.9) and goal[2] == pytest.approx(0.2)


@pytest.mark.parametrize("target, expected", [
    ((1.0, 0.0, 0.0), 0.0), ((1.0, 0.5, 0.0), math.atan2(0.5, 1.0)), ((0.0, 1.0, 0.0), math.pi / 4),
    ((-1.0, -0.1, 0.0), -math.pi / 4), ((0.0, 0.0, 1.0), 0.0)])
def test_yaw_toward_the_target_clamped(target, expected):
    assert goal_yaw(np.zeros(3), np.array(target), P) == pytest.approx(expected)


def test_tool_axis_is_horizontal_and_toward_the_operator():
    a = tool_axis(0.3)
    assert np.linalg.norm(a) == pytest.approx(1.0) and a[2] == 0.0 and a[0] > 0.0


def test_params_from_dict_are_checked():
    with pytest.raises(ConfigError, match="alpha"):
        GoalParams.from_dict({"alpha": 1.5})
    with pytest.raises(ConfigError, match="bogus"):
        GoalParams.from_dict({"bogus": 1})
    assert GoalParams.from_dict({"alpha": 0.7}).alpha == 0.7
    assert P.bounds_upper == (0.9, 0.9, 1.2) and P.yaw_limit_rad == pytest.approx(math.pi / 4)


def test_the_yaw_holds_the_tools_when_the_target_is_under_the_tip():
    p = GoalParams.from_dict({})
    tip = np.array([0.3, 0.0, 0.55])
    near = tip + np.array([0.002, -0.01, 0.0])  # noise around a point target
    assert goal_yaw(tip, near, p, current_yaw_rad=0.2) == pytest.approx(0.2)
    assert goal_yaw(tip, near, p, current_yaw_rad=1.5) == pytest.approx(np.pi / 4)  # still clamped
    far = tip + np.array([0.2, 0.2, 0.0])
    assert goal_yaw(tip, far, p, current_yaw_rad=0.2) == pytest.approx(np.pi / 4)
