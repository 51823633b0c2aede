"""The servo loop in-process (simulator, perception, Master, replanner): a static ball."""
import numpy as np

from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.master import EINH, ETOH
from hybrid_vs.sim.simulation import Simulation

BALL = [0.15, 0.25, 0.55]


def test_the_tip_touches_a_static_ball_switching_to_einh():
    sim = Simulation("ball", 0.25, seed=3, waypoints=[BALL], render_workers=0)
    try:
        loop = ServoLoop(sim, "hybrid")
        goal = loop.config.goal
        modes, errors = [], []
        while sim.time < 8.0:
            step = loop.step()
            if step.decision is not None:
                modes.append(step.decision.mode)
            errors.append(goal.error_m(sim.tip_position(sim.controller.q), np.array(BALL)))
    finally:
        sim.close()
    assert modes[0] == ETOH and EINH in modes
    assert max(errors[-250:]) < goal.tolerance_m  # the last second (4 ms steps) within 5 mm
    assert errors[0] > 0.3
    assert 2 <= loop.scheduler.status.segments_sent <= 8
    assert loop.scheduler.status.segments_lost == 0
