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
