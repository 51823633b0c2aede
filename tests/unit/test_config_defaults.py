"""Every default is written once, in config/*.yaml: the launch files' args that repeat one (a
launch file cannot read YAML) must agree with it, and the cores read it from there."""
import xml.etree.ElementTree as ET

import pytest

from hybrid_vs.arm.trajectory import ArmLimits, default_tcp_speed_limit
from hybrid_vs.config import load_config, package_root
from hybrid_vs.experiments.servoing import TrialRules

LAUNCH = package_root() / "launch"


def launch_arg_defaults(name):
    """(file, default) of every <arg name=name default=...> in the launch files."""
    found = []
    for path in sorted(LAUNCH.glob("*.launch")):
        for arg in ET.parse(path).getroot().iter("arg"):
            if arg.get("name") == name and arg.get("default") is not None:
                found.append((path.name, arg.get("default")))
    return found


@pytest.mark.parametrize("arg, value", [
    ("tcp_speed_limit", lambda: load_config("workcell")["tcp_speed_limit_mps"]),
    ("fusion_max_age", lambda: load_config("fusion")["max_age_s"]),
])
def test_the_launch_files_defaults_are_the_configs(arg, value):
    found = launch_arg_defaults(arg)
    assert found, f"no launch file declares {arg}"
    for name, default in found:
        assert float(default) == pytest.approx(float(value())), (name, arg, default)


def test_the_arm_limits_take_the_configs_tcp_speed_limit():
    assert ArmLimits.from_config().tcp_speed_limit == default_tcp_speed_limit() == 0.25
    assert ArmLimits.from_config(0.1).tcp_speed_limit == 0.1


def test_a_scenarios_trial_rules_are_the_defaults_unless_it_overrides_them():
    defaults = load_config("scenarios")["defaults"]["trial"]
    assert TrialRules.of({}) == TrialRules(defaults["timeout_s"], defaults["settle_s"], defaults["check_rate_hz"])
    assert TrialRules.of({"trial": {"timeout_s": 5.0}}).timeout_s == 5.0


def test_a_bad_trial_rule_is_a_config_error_naming_it():
    from hybrid_vs.config import ConfigError
    with pytest.raises(ConfigError, match="scenarios.trial.check_rate_hz"):
        TrialRules.of({"trial": {"check_rate_hz": 0.0}})
    with pytest.raises(ConfigError, match="settle"):
        TrialRules.of({"trial": {"settle": 0.5}})   # the old key, without its unit
