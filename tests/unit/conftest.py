"""The unit tests run in the ideal world (config/sim.yaml with ``world: ideal``): they test the
machinery, deterministic to the millimetre; the experiments carry the real cell's error sources.
A test that wants config/sim.yaml as it is reads it with :func:`paper_sim_config`."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import pytest

import hybrid_vs.config as hv_config

_load_yaml = hv_config.load_yaml


def _load_ideal(path: Path | str) -> Any:
    data = _load_yaml(path)
    if Path(path).name == "sim.yaml" and isinstance(data, dict):
        data["world"] = "ideal"
    return data


def paper_sim_config() -> dict:
    """config/sim.yaml as it is (its own world, the error sources on)."""
    return _load_yaml(hv_config.config_path("sim"))


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: runs the in-process simulation for seconds of wall time "
                                       "(`-m 'not slow'` leaves them out; make test runs them)")


@pytest.fixture(scope="session", autouse=True)
def _ideal_world() -> Iterator[None]:
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(hv_config, "load_yaml", _load_ideal)
        yield


@pytest.fixture(scope="module")
def solver():
    """The touch tool's tip IK on the workcell (world -> tip), for a test module."""
    from hybrid_vs.description import workcell_urdf
    from hybrid_vs.kinematics import IKSolver
    from hybrid_vs.urdf_chain import UrdfModel
    return IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")


@pytest.fixture(scope="module")
def limits():
    """The arm's limits at a TCP speed limit of 0.25 m/s."""
    from hybrid_vs.arm.trajectory import ArmLimits
    return ArmLimits.from_config(0.25)
