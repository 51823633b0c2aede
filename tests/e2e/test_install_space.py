"""The package from `catkin_make install`'s install space: with only install/setup.bash sourced
(no source tree on the path), the config is found in share/hybrid_vs and the nodes run."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WS = ROOT / ".ws"


@pytest.fixture(scope="module")
def install_space() -> Path:
    if not (WS / "build").is_dir():
        pytest.fail(f"no catkin build in {WS}: run `make test` (it builds the workspace)")
    build = "cd .ws && catkin_make install > catkin_install.log 2>&1 || (tail -40 catkin_install.log; exit 1)"
    done = subprocess.run(["bash", "-c", build], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return WS / "install"


def run_installed(install: Path, command: str) -> subprocess.CompletedProcess:
    """``command`` in a shell that sees only the install space (and the venv's packages)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ROS_", "CMAKE_", "PYTHONPATH"))}
    env["PATH"] = f"{ROOT / '.venv' / 'bin'}:/usr/bin:/bin"
    script = f"source {install}/setup.bash && cd /tmp && {command}"
    return subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True, timeout=120)


def test_the_installed_package_finds_its_config(install_space):
    probe = ("import hybrid_vs.config as c; print(c.__file__); print(c.CONFIG_DIR); "
             "print(sorted(c.load_config('scenarios')['scenarios']))")
    done = run_installed(install_space, f'python -c "{probe}"')
    assert done.returncode == 0, done.stderr
    module, config_dir, scenarios = done.stdout.strip().splitlines()[-3:]
    assert str(install_space) in module and str(ROOT / "src") not in module
    assert Path(config_dir) == install_space / "share" / "hybrid_vs" / "config"
    assert "ball" in scenarios


def test_an_installed_node_runs(install_space):
    done = run_installed(install_space, "rosrun hybrid_vs workcell_description --scenario ball")
    assert done.returncode == 0, done.stderr
    assert "<robot" in done.stdout and "tip" in done.stdout
