"""The servo loop in-process (simulator, perception, Master, replanner): a static ball."""
import numpy as np

from hybrid_vs.arm.trajectory import CommandRefused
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


def test_refused_segments_are_resent_after_the_backoff_and_the_servo_converges():
    sim = Simulation("ball", 0.25, seed=3, waypoints=[BALL], render_workers=0)
    try:
        loop = ServoLoop(sim, "hybrid")
        command = sim.command_trajectory
        refusals = []

        def refuse_three(traj):   # as the controller refuses a goal: the arm carries on as it was
            if len(refusals) < 3:
                refusals.append(sim.time)
                raise CommandRefused("its first point is off the controller's reference")
            command(traj)

        sim.command_trajectory = refuse_three
        while sim.time < 10.0:
            loop.step()
        tip = sim.tip_position(sim.controller.q)
    finally:
        sim.close()
    backoff = loop.scheduler.params.refusal_backoff_s
    assert len(refusals) == 3 and [t for t, _ in loop.refused] == refusals
    gaps = np.diff(refusals)
    assert gaps[0] >= backoff - 1e-6 and gaps[1] >= 2 * backoff - 1e-6   # not re-sent at every tick
    assert loop.scheduler.status.segments_refused == 3
    assert loop.config.goal.error_m(tip, np.array(BALL)) < loop.config.goal.tolerance_m
