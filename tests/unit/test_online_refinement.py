"""Tests of the Kinects' online refinement from the stereo (hybrid_vs.calibration.online)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hybrid_vs.calibration.io import load_calibration, shipped_calibration_file
from hybrid_vs.calibration.online import KinectRefiner, RefinerParams
from hybrid_vs.config import ConfigError
from hybrid_vs.experiments.refine import kinect_frames
from hybrid_vs.transforms import invert, make_transform

TRUE_T = make_transform(Rotation.from_euler("xyz", [-2.2, 0.1, 2.4]).as_matrix(), (1.1, 1.1, 1.3))
OFF_T = make_transform(Rotation.from_rotvec([0.002, -0.003, 0.001]).as_matrix(), (0.008, -0.006, 0.004)) @ TRUE_T
PARAMS = RefinerParams.from_config()


def feed(refiner, t0, seconds, speed=0.03, rng=None, rate_hz=15.0, name="kinect1", true_T=TRUE_T, noise=0.002,
         offset=(0.0, 0.0, 0.0)):
    """The target moves round a circle at ``speed``; the stereo sees it (noise), the Kinect
    (true pose) too; returns the time at the end."""
    rng = rng or np.random.default_rng(0)
    t = t0
    while t < t0 + seconds:
        angle = speed * t / 0.2
        p = np.array([0.1 + 0.2 * np.cos(angle), 0.2 * np.sin(angle), 0.5 + 0.1 * np.sin(0.5 * angle)])
        refiner.stereo(t, p + rng.normal(0.0, noise, 3) + np.asarray(offset))
        p_opt = (invert(true_T) @ np.append(p, 1.0))[:3] + rng.normal(0.0, noise, 3)
        refiner.kinect(name, t + 0.5 / rate_hz, p_opt)
        refiner.update(t)
        t += 1.0 / rate_hz
    return t


REGION = np.array([[x, y, z] for x in (-0.1, 0.3) for y in (-0.2, 0.2) for z in (0.4, 0.6)])   # the data's


def pose_error(a, b):
    """The largest distance (m) between the region's points placed by the two poses' views."""
    opt = (invert(b) @ np.c_[REGION, np.ones(len(REGION))].T).T
    return float(np.max(np.linalg.norm((a @ opt.T).T[:, :3] - REGION, axis=1)))


def test_a_kinect_off_by_a_centimetre_is_brought_back_at_the_limited_rate():
    refiner = KinectRefiner({"kinect1": OFF_T}, PARAMS)
    start = pose_error(OFF_T, TRUE_T)
    assert start > 0.01
    t, updates = 0.0, 0
    while t < 300.0:   # every step within the rate over the update period
        t = feed(refiner, t, PARAMS.update_period_s)
        st = refiner.state["kinect1"]
        if st.updates > updates:
            updates = st.updates
            assert st.last_step_m <= PARAMS.max_translation_m_per_min * PARAMS.update_period_s / 60.0 * 1.05
            assert st.last_step_rad <= PARAMS.max_rotation_rad_per_min * PARAMS.update_period_s / 60.0 * 1.05
    end = pose_error(refiner.world_T_optical["kinect1"], TRUE_T)
    assert end < 0.3 * start
    assert refiner.state["kinect1"].updates > 10
    assert refiner.state["kinect1"].rms_after_m <= refiner.state["kinect1"].rms_before_m + 1e-9


def test_pairs_in_fast_motion_far_off_or_without_stereo_are_dropped():
    refiner = KinectRefiner({"kinect1": TRUE_T}, PARAMS)
    feed(refiner, 0.0, 10.0, speed=0.5)                              # too fast
    assert refiner.state["kinect1"].rejected["fast"] > 100 and refiner.state["kinect1"].pairs == 0
    refiner = KinectRefiner({"kinect1": TRUE_T}, PARAMS)
    feed(refiner, 0.0, 10.0, offset=(0.0, 0.0, 0.2))               # a wrong blob, 20 cm off
    assert refiner.state["kinect1"].rejected["disagree"] > 100 and refiner.state["kinect1"].pairs == 0
    assert refiner.world_T_optical["kinect1"] is not None
    np.testing.assert_array_equal(refiner.world_T_optical["kinect1"], TRUE_T)   # nothing learned
    refiner = KinectRefiner({"kinect1": TRUE_T}, PARAMS)
    refiner.stereo(0.0, np.zeros(3))
    refiner.stereo(1.0, np.zeros(3))                                 # a gap of 1 s
    refiner.kinect("kinect1", 0.5, (invert(TRUE_T) @ np.array([0.0, 0.0, 0.0, 1.0]))[:3])
    assert refiner.state["kinect1"].rejected["no_stereo"] == 1
    with pytest.raises(KeyError):
        refiner.kinect("kinect9", 0.5, np.ones(3))


def test_a_right_pose_stays_put():
    refiner = KinectRefiner({"kinect1": TRUE_T}, PARAMS)
    feed(refiner, 0.0, 120.0)
    assert pose_error(refiner.world_T_optical["kinect1"], TRUE_T) < 0.0015


def test_the_refined_calibration_replaces_the_kinect_frames_only():
    base = load_calibration(shipped_calibration_file())
    start = base.frame("kinect2_ir_optical_frame").parent_T_child
    refiner = KinectRefiner({"kinect2": start}, PARAMS)
    refiner.world_T_optical["kinect2"] = start @ make_transform(np.eye(3), (0.01, 0.0, 0.0))
    out = refiner.refined(base, kinect_frames())
    np.testing.assert_allclose(out.frame("kinect2_ir_optical_frame").parent_T_child, refiner.world_T_optical["kinect2"])
    np.testing.assert_array_equal(out.frame("kinect1_ir_optical_frame").parent_T_child,
                                  base.frame("kinect1_ir_optical_frame").parent_T_child)
    np.testing.assert_array_equal(out.frame("stereo_optical_frame").parent_T_child,
                                  base.frame("stereo_optical_frame").parent_T_child)
    assert "refined online" in out.source and out.depth_corrections == base.depth_corrections


@pytest.mark.parametrize("bad", [{"min_pairs": 0}, {"window_pairs": 10}, {"max_speed_mps": -1.0},
                                 {"enabled": "yes"}, {"bogus": 1}])
def test_bad_parameters_are_refused(bad):
    with pytest.raises(ConfigError):
        RefinerParams.from_dict({**dataclasses.asdict(PARAMS), **bad})
