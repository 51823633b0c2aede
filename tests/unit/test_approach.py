"""The approach to a ball from in front (hybrid_vs.planning.approach)."""
import numpy as np
import pytest

from hybrid_vs.planning.approach import approach_via, chord_dig_m

C, R = np.zeros(3), 0.04
FRONT = np.array([-1.0, 0.0, 0.0])


def test_the_dig_of_a_line_into_the_ball():
    goal = C + R * FRONT
    assert chord_dig_m([-0.10, 0.0, 0.0], goal, C, R) == 0.0            # from in front: it only meets it
    assert chord_dig_m([0.0, 0.0, -R], goal, C, R) == pytest.approx(R - R / np.sqrt(2))   # from under it
    assert chord_dig_m([-0.036, 0.0, 0.0], goal, C, R) == 0.0            # from inside it, backing out
    assert chord_dig_m([0.0, 0.0, -0.10], [0.0, 0.0, 0.10], C, R) == pytest.approx(R)     # through it


@pytest.mark.parametrize("start", [[0.0, 0.0, -R], [0.0, R, 0.0], [R + 0.001, 0.0, 0.0], [0.0, 0.0, -0.035],
                                   [-0.02, 0.02, -0.03]])
def test_around_the_ball_in_steps_whose_chords_stay_outside(start):
    p, steps = np.array(start, dtype=float), 0
    while True:
        via = approach_via(p, C, R, FRONT, clearance_m=0.02, margin_m=0.001)
        if via is None:
            break
        assert chord_dig_m(p, via, C, R) < 1e-9                 # no step cuts into the ball
        assert np.linalg.norm(via - C) == pytest.approx(R + 0.02)
        p, steps = via, steps + 1
        assert steps <= 5
    assert steps >= 1
    assert chord_dig_m(p, C + R * FRONT, C, R) <= 0.001        # the last line comes in from the front


def test_a_tip_in_front_goes_straight():
    assert approach_via([-0.08, 0.01, 0.005], C, R, FRONT, 0.02, 0.001) is None
