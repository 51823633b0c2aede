"""Invalid launch arg values end roslaunch with a non-zero exit and a message naming the arg."""
import os
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.skipif(shutil.which("roslaunch") is None, reason="roslaunch is not installed")


@pytest.mark.parametrize("launch, arg, value", [
    ("workcell.launch", "mode", "bogus"),
    ("workcell.launch", "scenario", "nowhere"),
    ("workcell.launch", "tcp_speed_limit", "3.0"),
    ("workcell.launch", "sim", "maybe"),
    ("workcell.launch", "renderer", "raytracer"),
    ("workcell.launch", "build", "x"),
    ("experiment.launch", "build", "-2"),
    ("experiment.launch", "scenario", "idle"),
])
def test_an_invalid_arg_value_ends_the_launch_naming_it(launch, arg, value):
    # --nodes parses the launch file (and its includes) without starting anything.
    done = subprocess.run(["roslaunch", "--nodes", "hybrid_vs", launch, f"{arg}:={value}"], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "ROS_HOME": "/tmp/hybrid_vs_launch_args"})
    assert done.returncode != 0
    text = done.stdout + done.stderr
    assert f"invalid value for arg {arg}" in text and value in text, text[-500:]


def test_valid_args_parse():
    done = subprocess.run(["roslaunch", "--nodes", "hybrid_vs", "workcell.launch", "mode:=kinect_only"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-500:]
    assert "/replanner" in done.stdout and "/kinect1_tracker" in done.stdout
