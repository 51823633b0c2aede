"""The layering (docs/architecture.md): each module, imported alone in a fresh interpreter, loads
pybullet only if it is part of the simulator or the experiments, and rospy only if it is part of
``hybrid_vs.ros``. The ROS nodes' cores (arm, planning, perception, calibration, the Master) load
neither, so the real cell's hosts need no simulator."""
from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "hybrid_vs"
PROBE = ("import importlib, json, sys; importlib.import_module(sys.argv[1]); "
         "print(json.dumps(sorted(m for m in ('pybullet', 'rospy') if m in sys.modules)))")
SIMULATOR = ("hybrid_vs.sim", "hybrid_vs.experiments")
ROS = ("hybrid_vs.ros",)


def modules() -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages([str(SRC)], "hybrid_vs.") if not m.name.endswith("__main__"))


def loads(module: str) -> set:
    done = subprocess.run([sys.executable, "-c", PROBE, module], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


def _within(module: str, roots: tuple) -> bool:
    return any(module == r or module.startswith(r + ".") for r in roots)


def test_every_package_is_found():
    found = set(modules())
    for pkg in ("arm", "planning", "perception", "calibration", "ros", "sim", "experiments"):
        assert f"hybrid_vs.{pkg}" in found
    assert "hybrid_vs.planning.replanner" in found and "hybrid_vs.arm.trajectory" in found


@pytest.mark.parametrize("module", modules())
def test_module_loads_only_its_layer(module):
    got = loads(module)
    if not _within(module, SIMULATOR):
        assert "pybullet" not in got, f"{module} loads pybullet"
    if not _within(module, ROS):
        assert "rospy" not in got, f"{module} loads rospy"


def test_the_probe_sees_what_a_module_loads():
    """The check can fail: the simulator's world module does load pybullet."""
    assert "pybullet" in loads("hybrid_vs.sim.world")
    assert "rospy" in loads("hybrid_vs.ros.params")
