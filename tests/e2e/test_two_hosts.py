"""End to end: the paper's two workstations as two hosts. The test makes two network namespaces
joined by a veth pair (control 10.77.0.1, etoh 10.77.0.2), runs roscore and control.launch on the
control host and etoh.launch on the etoh host, each with its own ROS_IP, and checks that the
servo still converges on a static ball (tests/rostest/servo_test.py, run as a node on the control
host), with the Kinect trackers and fusion really on the other host.

Needs root (ip netns). It fails, rather than skips, where it cannot make the namespaces, unless
HYBRID_VS_SKIP_NETNS=1 says to skip it.
"""
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HOSTS = {"control": ("hvs_control", "10.77.0.1", "hvs-c"), "etoh": ("hvs_etoh", "10.77.0.2", "hvs-e")}
MASTER_URI = f"http://{HOSTS['control'][1]}:11311"
WAYPOINT = "[[0.15, 0.25, 0.55]]"
WALL_TIMEOUT_S = 300


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=30)


def delete_namespaces() -> None:
    for ns, _ip, _dev in HOSTS.values():
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


@pytest.fixture
def two_hosts(tmp_path):
    if os.environ.get("HYBRID_VS_SKIP_NETNS") == "1":
        pytest.skip("HYBRID_VS_SKIP_NETNS=1")
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.fail("the two-host test needs root and iproute2 (ip netns); HYBRID_VS_SKIP_NETNS=1 skips it")
    delete_namespaces()
    c_ns, c_dev = HOSTS["control"][0], HOSTS["control"][2]
    e_ns, e_dev = HOSTS["etoh"][0], HOSTS["etoh"][2]
    for ns in (c_ns, e_ns):
        sh("ip", "netns", "add", ns)
        sh("ip", "-n", ns, "link", "set", "lo", "up")
    sh("ip", "link", "add", c_dev, "netns", c_ns, "type", "veth", "peer", "name", e_dev, "netns", e_ns)
    for ns, ip, dev in HOSTS.values():
        sh("ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", dev)
        sh("ip", "-n", ns, "link", "set", dev, "up")
    procs = []

    def start(host: str, command: str, log: str) -> subprocess.Popen:
        ns = HOSTS[host][0]
        with open(tmp_path / log, "w") as stream:
            proc = subprocess.Popen(["ip", "netns", "exec", ns, "bash", "-c", f"source env.sh && exec {command}"],
                                    cwd=ROOT, env=host_env(host, tmp_path), stdout=stream,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(proc)
        return proc

    yield start
    for proc in reversed(procs):
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    for proc in reversed(procs):
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    delete_namespaces()


def host_env(host: str, tmp_path: Path) -> dict:
    """The environment of a process on ``host``: its ROS_IP, the master on the control host, and
    none of this shell's loopback settings (env.sh then leaves the loopback shim out)."""
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_HOSTNAME", "ROS_IP", "ROS_MASTER_URI", "LD_PRELOAD")}
    env.update(ROS_IP=HOSTS[host][1], ROS_MASTER_URI=MASTER_URI, ROS_HOME=str(tmp_path / host))
    return env


def wait_for_master(timeout_s: float, tmp_path: Path) -> None:
    """Wait until the master answers on the control host's address, and set /use_sim_time."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        probe = subprocess.run(["ip", "netns", "exec", HOSTS["control"][0], "bash", "-c",
                                "source env.sh && rosparam set /use_sim_time true"],
                               cwd=ROOT, env=host_env("control", tmp_path), capture_output=True, text=True, timeout=30)
        if probe.returncode == 0:
            return
        time.sleep(0.5)
    raise AssertionError(f"no ROS master at {MASTER_URI} within {timeout_s} s")


def node_uri(host: str, node: str, tmp_path: Path) -> str:
    """The XML-RPC URI that the master holds for ``node``, asked from ``host``."""
    ask = f"import rosgraph; print(rosgraph.Master('/two_hosts_probe').lookupNode('{node}'))"
    out = subprocess.run(["ip", "netns", "exec", HOSTS[host][0], "bash", "-c", f"source env.sh && python -c \"{ask}\""],
                         cwd=ROOT, env=host_env(host, tmp_path), capture_output=True, text=True, timeout=60)
    return out.stdout + out.stderr


def test_the_servo_converges_with_the_etoh_nodes_on_another_host(two_hosts, tmp_path):
    start = two_hosts
    roscore = start("control", "roscore -p 11311", "roscore.log")
    wait_for_master(60, tmp_path)
    start("control", f"roslaunch --wait hybrid_vs control.launch scenario:=ball real_time_factor:=0 world:=ideal "
                     f"waypoints:='{WAYPOINT}'", "control.log")
    start("etoh", "roslaunch --wait hybrid_vs etoh.launch scenario:=ball", "etoh.log")
    checker = start("control", f"python {ROOT}/tests/rostest/servo_test.py _radius:=0.04 _tolerance:=0.005 "
                               f"_hold:=1.0 _wall_timeout:={WALL_TIMEOUT_S - 60} --text", "servo_test.log")
    try:
        code = checker.wait(timeout=WALL_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        code = None
    logs = {name: (tmp_path / name).read_text()[-3000:] for name in ("servo_test.log", "etoh.log", "control.log")}
    assert roscore.poll() is None, "roscore died"
    assert code == 0, f"the servo did not converge across the two hosts (exit {code}):\n{logs['servo_test.log']}"
    for node, host in (("/kinect1_tracker", "etoh"), ("/etoh_fusion", "etoh"), ("/replanner", "control"),
                       ("/pybullet_bridge", "control")):
        uri = node_uri("control" if host == "etoh" else "etoh", node, tmp_path)  # asked from the other host
        assert f"http://{HOSTS[host][1]}:" in uri, f"{node} is not on the {host} host: {uri}"
    print(logs["servo_test.log"][-600:])
