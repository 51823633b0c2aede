"""The simulator without ROS: schedule of what is published, hidden mounts, determinism."""
import math

import numpy as np
import pytest

from hybrid_vs.arm.trajectory import CommandRefused, trajectory_from_points
from hybrid_vs.calibration.io import nominal_calibration
from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.kinematics import load_ur_model
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.transforms import invert

NAMES = list(load_ur_model().joint_names)


@pytest.fixture(scope="module")
def sim():
    s = Simulation("idle", tcp_speed_limit=0.25, render_workers=0)
    yield s
    s.close()


def run_for(sim, seconds):
    outs = []
    end = sim.time + seconds
    while sim.time < end - 1e-9:
        outs.append(sim.step())
    return outs


def test_rates_and_latency(sim):
    outs = run_for(sim, 1.0)
    joint_states = [o.joint_state for o in outs if o.joint_state]
    truths = [o.truth for o in outs if o.truth]
    frames = [f for o in outs for f in o.frames]
    assert len(joint_states) == pytest.approx(125, abs=1)
    assert len(truths) == pytest.approx(50, abs=1)
    per_camera = {}
    for f in frames:
        per_camera.setdefault(f.camera, []).append(f)
    # 1 s at 5 Hz / 10 Hz, less the frames still in flight (0.1 s latency)
    assert {k: len(v) for k, v in per_camera.items() if k != "stereo"} == \
        {f"kinect{i}": pytest.approx(5, abs=1) for i in range(1, 5)}
    assert len(per_camera["stereo"]) == pytest.approx(9, abs=1)
    kinect = per_camera["kinect1"][0]
    assert kinect.bgr.shape == (424, 512, 3) and kinect.bgr.dtype == np.uint8
    assert kinect.depth_mm.shape == (424, 512) and kinect.depth_mm.dtype == np.uint16
    assert np.count_nonzero(kinect.depth_mm) > 0.2 * kinect.depth_mm.size
    stereo = per_camera["stereo"][0]
    assert stereo.bgr.shape == (480, 720, 3) and stereo.disparity.dtype == np.float32


def test_true_mounts_differ_from_the_design_by_a_hidden_error(sim):
    cal = nominal_calibration()
    for i in range(1, 5):
        err = invert(cal.frame(f"kinect{i}_ir_optical_frame").parent_T_child) @ sim.world.kinect_pose(f"kinect{i}")
        offset = np.linalg.norm(err[:3, 3])
        angle = math.acos(max(-1.0, min(1.0, (np.trace(err[:3, :3]) - 1.0) / 2.0)))
        assert 1e-4 < offset < 0.1 and 1e-4 < angle < 0.1


def test_executes_a_trajectory(sim):
    q0 = sim.controller.q.copy()
    goal = q0 + np.array([0.05, 0.0, -0.05, 0.05, 0.0, 0.1])
    sim.command_trajectory(trajectory_from_points(NAMES, NAMES, [goal.tolist()], [1.5], [[0.0] * 6]))
    run_for(sim, 2.0)
    assert np.max(np.abs(sim.world.arm_positions() - goal)) < 1e-3


def test_refused_command_leaves_the_arm_alone(sim):
    q0 = sim.controller.q.copy()
    bad = q0.copy()
    bad[2] = 3.5
    with pytest.raises(CommandRefused):
        sim.command_trajectory(trajectory_from_points(NAMES, NAMES, [bad.tolist()], [10.0]))
    run_for(sim, 0.2)
    np.testing.assert_allclose(sim.controller.q, q0)
    assert sim.refusals["trajectory"] >= 1


def test_target_truth_follows_the_demonstrator(sim):
    truth = next(o.truth for o in run_for(sim, 0.1) if o.truth)
    expected = load_config("scenarios")["scenarios"]["idle"]["demonstrator"]["waypoints"][0]
    np.testing.assert_allclose(truth.world_T_target[:3, 3], expected, atol=1e-9)


def test_same_seed_same_frames():
    a = Simulation("idle", 0.25, seed=3, render_workers=0)
    b = Simulation("idle", 0.25, seed=3, render_workers=0)
    try:
        fa = [f for o in run_for(a, 0.3) for f in o.frames]
        fb = [f for o in run_for(b, 0.3) for f in o.frames]
        assert [f.camera for f in fa] == [f.camera for f in fb]
        for x, y in zip(fa, fb):
            np.testing.assert_array_equal(x.bgr, y.bgr)
            if x.depth_mm is not None:
                np.testing.assert_array_equal(x.depth_mm, y.depth_mm)
    finally:
        a.close()
        b.close()


def test_unknown_scenario_is_a_config_error():
    with pytest.raises(ConfigError, match="bogus"):
        Simulation("bogus", 0.25, enable_cameras=False)


def test_workers_render_what_inline_renders():
    inline = Simulation("idle", 0.25, seed=5, render_workers=0)
    pooled = Simulation("idle", 0.25, seed=5, render_workers=2)
    try:
        fi = {f.camera: f for o in run_for(inline, 0.35) for f in o.frames}
        fp = {f.camera: f for o in run_for(pooled, 0.35) for f in o.frames}
        assert fi.keys() == fp.keys()
        for cam in fi:
            # Layered rendering (static background + dynamic layer) matches drawing it whole.
            diff = np.abs(fi[cam].bgr.astype(int) - fp[cam].bgr.astype(int))
            assert np.mean(diff > 40) < 0.01, cam
    finally:
        inline.close()
        pooled.close()


def test_a_grasped_prop_follows_the_tip_and_falls_when_released():
    from hybrid_vs.arm.trajectory import rest_to_rest
    sim = Simulation("hand", 0.25, seed=1, enable_cameras=False)
    try:
        tip = sim.world.link_pose("tip")[:3, 3]
        sim.world.place("cube", tip)
        sim.grasp("cube")
        q_goal = sim.controller.q + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
        move = rest_to_rest(sim.controller.q, q_goal, sim.limits, sim.tip_position, 0.8)
        sim.command_trajectory(move)
        while sim.time < move.duration + 0.1:
            sim.step()
        held = sim.world.prop_pose("cube")[:3, 3]
        assert np.linalg.norm(held - sim.world.link_pose("tip")[:3, 3]) < 1e-3
        assert np.linalg.norm(held - tip) > 0.05
        sim.release()
        for _ in range(100):
            sim.step()
        assert sim.world.prop_pose("cube")[2, 3] < held[2] - 0.05  # it falls
    finally:
        sim.close()


def test_closing_with_frames_in_flight_lets_the_workers_end_by_themselves():
    """A worker blocked sending a frame nobody reads ends when the simulation closes: exit code 0,
    not the SIGTERM of the join's timeout."""
    sim = Simulation("ball", tcp_speed_limit=0.25, render_workers=2)
    procs = list(sim.pool._procs)
    while sim.time < 2.05:        # frames are in flight at every instant after the first
        sim.step()
    assert sim._in_flight
    sim.close()
    assert [p.returncode for p in procs] == [0, 0]
