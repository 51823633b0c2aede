"""The hold rules (hybrid_vs.planning.hold) that the replanner node and the in-process loop share."""
import numpy as np
import pytest

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.planning.hold import HoldRules, ServoInputs

Q = np.zeros(6)


def fresh(now=10.0):
    inputs = ServoInputs(HoldRules(joint_state_timeout_s=0.5, target_timeout_s=1.0))
    inputs.joint_state(now, Q)
    inputs.new_target(now, now - 0.1, [0.1, 0.2, 0.3])
    return inputs


def test_fresh_inputs_servo():
    tick = fresh().tick(10.2)
    assert tick.hold == "" and tick.target[0] == pytest.approx(9.9)
    np.testing.assert_allclose(tick.target[1], [0.1, 0.2, 0.3])


@pytest.mark.parametrize("change, now, why", [
    (lambda i: None, 10.6, "joint states 0.60 s old"),
    (lambda i: i.joint_state(11.1, Q), 11.2, "no /master/target for 1.20 s"),
    (lambda i: i.lost(True), 10.1, "the Master reports no target"),
])
def test_each_rule_holds_the_arm(change, now, why):
    inputs = fresh()
    change(inputs)
    tick = inputs.tick(now)
    assert tick.hold == why and tick.target is None


def test_nothing_yet_holds():
    inputs = ServoInputs(HoldRules())
    assert inputs.tick(0.0).hold == "no joint states yet" and inputs.tick(0.0).q is None
    inputs.joint_state(0.0, Q)
    assert inputs.tick(0.1).hold == "the Master has no current target"


def test_the_rules_come_from_config_and_bad_values_are_named():
    rules = HoldRules.from_dict(load_config("replanner")["hold"])
    assert rules.joint_state_timeout_s > 0 and rules.target_timeout_s > 0
    with pytest.raises(ConfigError, match="replanner.hold.target_timeout_s"):
        HoldRules.from_dict({"target_timeout_s": -1})
    with pytest.raises(ConfigError, match="replanner.hold"):
        HoldRules.from_dict({"typo_s": 1.0})


def test_a_selection_without_target_holds_at_once_and_one_with_it_servos():
    inputs = fresh()
    inputs.selection(10.1, False, 10.1, [0.0, 0.0, 0.0], False)
    assert inputs.tick(10.1).hold == "the Master has no current target"
    inputs.selection(10.2, True, 10.15, [0.3, 0.2, 0.1], False)
    tick = inputs.tick(10.2)
    assert tick.hold == "" and tick.target[0] == pytest.approx(10.15)
    inputs.selection(10.3, True, 10.25, [0.3, 0.2, 0.1], True)
    assert inputs.tick(10.3).hold == "the Master reports no target"


def test_without_a_speed_scaling_topic_the_controllers_clock_is_the_nodes():
    inputs = fresh()
    assert inputs.controller_time(12.5) == 12.5 and inputs.tick(10.1).driver == ""


def test_the_controllers_clock_runs_at_the_speed_scaling_factor():
    inputs = fresh()
    inputs.speed_scaling(10.0, 1.0)
    inputs.speed_scaling(11.0, 0.5)      # 1 s at full speed, then half
    assert inputs.controller_time(12.0) == pytest.approx(11.5)
    inputs.speed_scaling(13.0, 0.0)      # 2 s at half: 1 s of trajectory time; then paused
    assert inputs.controller_time(20.0) == pytest.approx(12.0)
    inputs.joint_state(20.0, Q)
    inputs.new_target(20.0, 20.0, [0.1, 0.2, 0.3])
    tick = inputs.tick(20.0)
    assert tick.driver == "paused" and tick.target is None and "speed scaling 0" in tick.hold
    inputs.speed_scaling(21.0, 1.0)
    inputs.joint_state(21.0, Q)
    inputs.new_target(21.0, 21.0, [0.1, 0.2, 0.3])
    tick = inputs.tick(21.0)
    assert tick.driver == "" and tick.hold == "" and tick.controller_s == pytest.approx(12.0)


@pytest.mark.parametrize("state, why", [
    (dict(program_running=False), "the robot program is not running"),
    (dict(safety_mode=3), "protective stop"),
])
def test_a_stopped_driver_holds_the_servo_until_it_clears(state, why):
    inputs = fresh()
    inputs.driver_state(**state)
    tick = inputs.tick(10.1)
    assert tick.driver == "stopped" and tick.hold == why and tick.target is None
    inputs.driver_state(program_running=True, safety_mode=1)
    assert inputs.tick(10.1).driver == ""


def test_servo_tick_pauses_without_dropping_and_forgets_the_segment_when_stopped():
    from hybrid_vs.planning.hold import TickInputs
    from hybrid_vs.planning.replanner import servo_tick

    class Scheduler:   # records what servo_tick asks of it
        def __init__(self):
            self.calls, self.resets = [], 0
            self.status = type("Status", (), {"state": ""})()

        def tick(self, now, q, target):
            self.calls.append(now)

        def reset(self):
            self.resets += 1

    s = Scheduler()
    servo_tick(s, TickInputs(Q, None, "speed scaling 0: the robot is paused", "paused", 5.0))
    assert s.calls == [] and s.resets == 0 and "paused" in s.status.state
    servo_tick(s, TickInputs(Q, None, "protective stop", "stopped", 5.0))
    assert s.calls == [] and s.resets == 1 and "protective stop" in s.status.state
    servo_tick(s, TickInputs(Q, (1.0, np.zeros(3)), "", "", 7.5))
    assert s.calls == [7.5]    # on the controller's clock


def test_at_full_speed_the_controllers_clock_is_exactly_the_nodes():
    inputs = fresh()
    for k in range(1000):
        inputs.speed_scaling(10.0 + 0.008 * k, 1.0)
    assert inputs.controller_time(17.993) == 17.993
