"""Fault injection (hybrid_vs.experiments.faults): each fault's effect on frames and on the
world, and short servoing runs under the faults that must stop or redirect the arm."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from hybrid_vs.config import ConfigError
from hybrid_vs.experiments import cli
from hybrid_vs.experiments.faults import FAULTS, make_fault
from hybrid_vs.experiments.pipeline import PerceptionPipeline
from hybrid_vs.master import EINH, ETOH
from hybrid_vs.sim.rendering import Frame
from hybrid_vs.sim.simulation import Simulation

pytestmark = pytest.mark.slow  # in-process simulations

MIN_TOUCHED = {"depth_holes": 0.5}  # holes over a third of an image can hide the ball from every camera


def kinect(camera, t):
    return Frame(camera, t, np.zeros((4, 4, 3), np.uint8), depth_mm=np.full((40, 50), 900, np.uint16))


def stereo(t):
    return Frame("stereo", t, np.zeros((4, 4, 3), np.uint8), disparity=np.full((40, 50), 30.0, np.float32))


def test_every_fault_is_configured_and_a_bogus_one_is_refused():
    for name in FAULTS:
        assert make_fault(name, 1).name == name
    with pytest.raises(ConfigError, match="bogus"):
        make_fault("bogus", 1)


def test_a_downed_kinect_sends_nothing_while_down_and_comes_back():
    fault = make_fault("kinect_down", 1, {"camera": "kinect1", "down_s": 4.0, "period_s": 8.0})
    frames = [kinect("kinect1", 0.0), kinect("kinect2", 0.0)]
    assert [f.camera for f in fault.frames(frames, 1.0, None)] == ["kinect2"]
    assert [f.camera for f in fault.frames(frames, 5.0, None)] == ["kinect1", "kinect2"]


def test_half_the_frames_are_dropped():
    fault = make_fault("drop_half", 3, {"p": 0.5})
    kept = sum(len(fault.frames([kinect("kinect1", t)], t, None)) for t in np.arange(0.0, 200.0, 0.2))
    assert 400 < kept < 600


def test_a_frozen_camera_repeats_its_frame_with_the_old_stamp():
    fault = make_fault("freeze", 1, {"camera": "kinect2", "after_s": 3.0})
    assert fault.frames([kinect("kinect2", 2.8)], 2.8, None)[0].capture_time == 2.8
    first = fault.frames([kinect("kinect2", 3.0)], 3.0, None)[0]
    later = fault.frames([kinect("kinect2", 9.0)], 9.0, None)[0]
    assert first.capture_time == later.capture_time == 3.0


def test_depth_holes_make_invalid_rectangles_in_every_image():
    fault = make_fault("depth_holes", 1, {"holes": 3, "max_side": 0.35})
    k, s = fault.frames([kinect("kinect1", 0.0), stereo(0.0)], 0.0, None)
    assert 0 < np.count_nonzero(k.depth_mm == 0) < k.depth_mm.size
    assert 0 < np.count_nonzero(np.isnan(s.disparity)) < s.disparity.size


def test_the_stereo_goes_dark_on_the_final_approach_only():
    fault = make_fault("stereo_lost", 1, {"near_m": 0.06, "lost_s": 3.0})
    sim = SimpleNamespace(tip_position=lambda q: np.zeros(3), controller=SimpleNamespace(q=None))
    far = SimpleNamespace(sim=sim, mode=EINH, decision=SimpleNamespace(target=SimpleNamespace(
        position_world=np.array([0.2, 0.0, 0.0]))))
    near = SimpleNamespace(sim=sim, mode=EINH, decision=SimpleNamespace(target=SimpleNamespace(
        position_world=np.array([0.03, 0.0, 0.0]))))
    assert len(fault.frames([stereo(0.0)], 0.0, far)) == 1
    assert fault.frames([stereo(1.0), kinect("kinect1", 1.0)], 1.0, near)[0].camera == "kinect1"
    assert fault.frames([stereo(3.9)], 3.9, SimpleNamespace(**{**vars(near), "mode": ETOH})) == []
    assert len(fault.frames([stereo(4.1)], 4.1, far)) == 1


@pytest.mark.parametrize("fault", ["kinect_down", "drop_half", "freeze", "depth_holes", "stereo_lost", "occlusion"])
def test_the_servo_still_touches_the_ball_under_the_fault(tmp_path, fault, capsys):
    """Two ball trials under each sensor fault: the servo still touches the ball (the figures are
    printed)."""
    waypoints = tmp_path / "waypoints.yaml"
    waypoints.write_text("- [0.15, 0.25, 0.55]\n- [0.15, 0.05, 0.65]\n")
    out = tmp_path / fault
    assert cli.main(["--scenario", "ball", "--trials", "2", "--seed", "3", "--out", str(out),
                     "--waypoints", str(waypoints), "--workers", "0", "--fault", fault]) == 0
    summary = json.loads((out / "summary.json").read_text())
    with capsys.disabled():
        print(f"\n{fault}: success {summary['success_rate']:.2f}, time to goal {summary['median_time_to_goal_s']} s, "
              f"{summary['fault_events']} fault events")
    assert summary["fault_events"] > 0, "the fault never acted"
    rows = (out / "trials.csv").read_text().strip().splitlines()[1:]
    if fault == "stereo_lost":
        # Back to EtoH on the final approach (a second switch), and the servo still converges,
        # on the EtoH estimate: within the Kinects' error of the ball, not always within 5 mm.
        assert all(int(r.split(",")[7]) >= 2 for r in rows), rows
        assert all(r.split(",")[2] != "" for r in rows), rows
        assert all(float(r.split(",")[4]) < 25.0 for r in rows), rows
    else:
        # touches: converged, ending on the ball's surface (within the 5 mm tolerance); whether a
        # trial also pushed the held ball more than 5 mm on the way is the experiments' scoring
        touched = [r.split(",")[2] != "" and float(r.split(",")[4]) < 5.0 for r in rows]
        assert np.mean(touched) >= MIN_TOUCHED.get(fault, 1.0), rows


@pytest.mark.parametrize("fault", ["target_gone", "unreachable"])
def test_servoing_stops_and_goes_on_under_the_fault(tmp_path, fault):
    """target_gone: the ball leaves the cell for 3 s in the first trial, then the servo touches it.
    unreachable: the third waypoint is out of reach: that trial fails, the fourth touches the ball."""
    waypoints = tmp_path / "waypoints.yaml"
    waypoints.write_text("- [0.15, 0.25, 0.55]\n- [0.15, 0.05, 0.65]\n- [0.10, -0.20, 0.55]\n- [0.20, 0.10, 0.50]\n")
    out = tmp_path / fault
    trials = 1 if fault == "target_gone" else 4
    assert cli.main(["--scenario", "ball", "--trials", str(trials), "--seed", "3", "--out", str(out),
                     "--waypoints", str(waypoints), "--workers", "0", "--fault", fault]) == 0
    summary = json.loads((out / "summary.json").read_text())
    rows = (out / "trials.csv").read_text().strip().splitlines()[1:]
    assert summary["fault"] == fault and summary["fault_events"] >= 1
    success = [r.split(",")[1] == "1" for r in rows]
    if fault == "target_gone":
        assert success == [True], rows
        # The trial starts at 1 s; the ball is gone from 2 s to 5 s: no convergence before it is back.
        assert float(rows[0].split(",")[2]) > 4.0, "it converged while the ball was gone"
    else:
        touched = [r.split(",")[2] != "" and float(r.split(",")[4]) < 5.0 for r in rows]
        assert success[2] is False and "no convergence" in rows[2] and touched[3] is True, rows


def _perceive_ball(ball_world, pan_rad, seconds=1.5):
    """The ball held still at ``ball_world`` (m) with the arm at its home pose turned by
    ``pan_rad`` about the shoulder: detections per Kinect, and the fused estimates' errors (mm)
    and camera sets."""
    sim = Simulation("ball", 0.25, seed=3, waypoints=[list(ball_world)], render_workers=0)
    try:
        q = sim.controller.q.copy()
        q[0] += pan_rad
        sim.controller.q = q
        sim.world.set_arm(q)
        pipe = PerceptionPipeline(sim)
        detections, fused = {}, []
        while sim.time < seconds:
            for est in pipe.feed(sim.step()):
                detections[est.source] = detections.get(est.source, 0) + 1
                if est.source == "etoh":
                    truth = sim.world.prop_pose(sim.target)[:3, 3]
                    fused.append((1000.0 * float(np.linalg.norm(est.position_world - truth)), tuple(est.cameras)))
        return detections, fused
    finally:
        sim.close()


def test_the_arm_hides_the_ball_from_two_kinects_and_fusion_uses_the_other_two(capsys):
    """The ball held 12 cm behind the wrist as kinect1 sees it: the arm's wrist and tool hide it
    from kinect1 and kinect2, and fusion goes on with kinect3 and kinect4. Swinging the arm
    aside (the same ball) gives kinect1 its view back, so the arm was what hid it."""
    probe = Simulation("ball", 0.25, seed=3, enable_cameras=False)
    try:
        wrist = probe.world.link_pose("tool0")[:3, 3]
        camera = probe.world.kinect_pose("kinect1")[:3, 3]
    finally:
        probe.close()
    ball = wrist + 0.12 * (wrist - camera) / np.linalg.norm(wrist - camera)
    hidden, fused = _perceive_ball(ball, 0.0)
    clear, fused_clear = _perceive_ball(ball, 0.8)
    errors = [e for e, _cams in fused]
    with capsys.disabled():
        print(f"\narm occlusion: detections {hidden} (arm aside: {clear}); fused error median "
              f"{np.median(errors):.1f} mm from {sorted(set(c for _e, c in fused))} "
              f"(arm aside: {np.median([e for e, _c in fused_clear]):.1f} mm)")
    assert hidden.get("kinect1", 0) == 0 and hidden.get("kinect2", 0) == 0, hidden
    assert clear.get("kinect1", 0) >= 4, clear
    assert len(fused) >= 10, "fusion stopped while the arm hid the ball from two Kinects"
    assert all(set(cams) <= {"kinect3", "kinect4"} for _e, cams in fused), fused
    assert np.median(errors) < 30.0, errors
