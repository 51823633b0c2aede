"""Tests of hybrid_vs.perception.trackers: the Kinect and stereo trackers on synthetic and
simulator frames, their failure reasons, TrackerParams and the view frustum."""
from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic import sphere_depth_m

from hybrid_vs.calibration.io import load_calibration, shipped_calibration_file
from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.perception.trackers import (
    NO_DETECTION_REASONS,
    Detection,
    Frustum,
    KinectTracker,
    NoDetection,
    StereoTracker,
    TrackerParams,
    load_tracker_params,
    with_measured_offset,
)
from hybrid_vs.transforms import make_transform, rpy_to_matrix, transform_points

PROFILES = load_profiles()
BALL = PROFILES["ball"]
RADIUS_M = 0.04
OFFSET_M = 2.0 * RADIUS_M / 3.0
RED_BGR = (10, 10, 173)          # the ball's red at shade 0.8
GREY_BGR = (90, 90, 90)
KINECT_INTR = PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
STEREO_INTR = PinholeIntrinsics.from_fov(720, 480, math.radians(45.0))
F_PX, BASELINE_M = STEREO_INTR.fx, 0.06
D_MIN, D_MAX = F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20
WORLD_T_OPTICAL = make_transform(rpy_to_matrix((-2.0, 0.3, 0.8)), (1.1, -0.9, 1.3))


def kinect_frame(centre=(0.10, -0.05, 1.50), wall_mm=2500, colour_grow_px=0):
    """A red sphere in front of a grey wall: bgr, uint16 depth (mm)."""
    z = sphere_depth_m(KINECT_INTR, centre, RADIUS_M)
    hit = np.isfinite(z)
    depth_mm = np.where(hit, np.rint(z * 1000.0), wall_mm).astype(np.uint16)
    coloured = sphere_depth_m(KINECT_INTR, centre, RADIUS_M + colour_grow_px * centre[2] / KINECT_INTR.fx)
    bgr = np.full((KINECT_INTR.height, KINECT_INTR.width, 3), GREY_BGR, np.uint8)
    bgr[np.isfinite(coloured)] = RED_BGR
    return bgr, depth_mm


def stereo_frame(centre=(0.02, 0.01, 0.30)):
    z = sphere_depth_m(STEREO_INTR, centre, RADIUS_M)
    hit = np.isfinite(z)
    disparity = np.where(hit, F_PX * BASELINE_M / np.where(hit, z, 1.0), 0.0).astype(np.float32)
    bgr = np.full((STEREO_INTR.height, STEREO_INTR.width, 3), GREY_BGR, np.uint8)
    bgr[hit] = RED_BGR
    return bgr, disparity


def run_stereo(tracker, bgr, disparity, pose=WORLD_T_OPTICAL, **overrides):
    args = dict(f_px=F_PX, baseline_m=BASELINE_M, cx=STEREO_INTR.cx, cy=STEREO_INTR.cy,
                min_disparity=D_MIN, max_disparity=D_MAX)
    args.update(overrides)
    return tracker.process(bgr, disparity, args["f_px"], args["baseline_m"], args["cx"], args["cy"],
                           args["min_disparity"], args["max_disparity"], pose)


# ----------------------------------------------------------------------------------------------
# synthetic frames
# ----------------------------------------------------------------------------------------------

def test_kinect_sphere_centre_with_offset():
    centre = np.array([0.10, -0.05, 1.50])
    bgr, depth_mm = kinect_frame(centre)
    result = KinectTracker(BALL, TrackerParams(center_offset_m=OFFSET_M)).process(
        bgr, depth_mm, KINECT_INTR, WORLD_T_OPTICAL)
    assert isinstance(result, Detection)
    assert np.linalg.norm(result.position_optical - centre) < 0.003
    np.testing.assert_allclose(result.position_world, transform_points(WORLD_T_OPTICAL, centre[None])[0],
                               atol=0.003)
    np.testing.assert_allclose(result.position_world,
                               transform_points(WORLD_T_OPTICAL, result.position_optical[None])[0], atol=1e-12)
    assert result.area_px > 200 and result.n_points == result.area_px
    u, v = KINECT_INTR.project(centre[None])[0]
    assert result.centroid_px == pytest.approx((u, v), abs=0.5)


def test_kinect_without_offset_sees_the_front_surface():
    centre = np.array([0.10, -0.05, 1.50])
    bgr, depth_mm = kinect_frame(centre)
    result = KinectTracker(BALL, TrackerParams(center_offset_m=0.0)).process(
        bgr, depth_mm, KINECT_INTR, np.eye(4))
    ray = centre / np.linalg.norm(centre)
    error = result.position_optical - centre
    assert error @ ray == pytest.approx(-OFFSET_M, abs=0.003)      # in front, along the ray
    assert np.linalg.norm(error - (error @ ray) * ray) < 0.001


def test_kinect_robust_rejects_background_at_the_rim():
    centre = np.array([0.10, -0.05, 1.50])
    bgr, depth_mm = kinect_frame(centre, colour_grow_px=2)   # colour silhouette 2 px wider than depth
    robust = KinectTracker(BALL, TrackerParams(center_offset_m=OFFSET_M, robust=True))
    plain = KinectTracker(BALL, TrackerParams(center_offset_m=OFFSET_M, robust=False))
    r = robust.process(bgr, depth_mm, KINECT_INTR, np.eye(4))
    p = plain.process(bgr, depth_mm, KINECT_INTR, np.eye(4))
    assert np.linalg.norm(r.position_optical - centre) < 0.004
    assert np.linalg.norm(p.position_optical - centre) > 0.1
    assert r.n_points < p.n_points == p.area_px


def test_stereo_sphere_centre_with_offset():
    centre = np.array([0.02, 0.01, 0.30])
    bgr, disparity = stereo_frame(centre)
    result = run_stereo(StereoTracker(BALL, TrackerParams(center_offset_m=OFFSET_M)), bgr, disparity)
    assert isinstance(result, Detection)
    # 2r/3 is the orthographic value: from 0.3 m the visible cap is smaller (2.5 mm here)
    assert np.linalg.norm(result.position_optical - centre) < 0.004
    np.testing.assert_allclose(result.position_world, transform_points(WORLD_T_OPTICAL, centre[None])[0],
                               atol=0.004)



def test_stereo_rest_average_takes_the_scatter_out_of_a_ball_at_rest_only():
    """Frames of a still ball whose disparity scatters (a per-frame shift, as one frame of a block
    matcher's noise moves the whole cap): averaged where the params say rest_average, each frame
    as it is otherwise; a ball that moves is taken as each frame comes."""
    rng = np.random.default_rng(2)
    centre = np.array([0.02, 0.01, 0.30])
    bgr, disparity = stereo_frame(centre)
    plain = StereoTracker(BALL, TrackerParams(center_offset_m=OFFSET_M))
    truth = run_stereo(plain, bgr, disparity).position_world       # without the scatter
    rest = StereoTracker(BALL, TrackerParams(center_offset_m=OFFSET_M, rest_average=True))
    assert plain.rest is None and rest.rest is not None
    plain_err, rest_err = [], []
    for k in range(30):
        noisy = (disparity * (1.0 + rng.normal(0.0, 0.006))).astype(np.float32)   # ~2 mm along the axis
        a = run_stereo(plain, bgr, noisy)
        b = rest.process(bgr, noisy, F_PX, BASELINE_M, STEREO_INTR.cx, STEREO_INTR.cy, D_MIN, D_MAX,
                         WORLD_T_OPTICAL, stamp_s=0.1 * k)
        np.testing.assert_allclose(b.position_world, transform_points(WORLD_T_OPTICAL, b.position_optical[None])[0],
                                   atol=1e-12)
        if k >= 8:
            plain_err.append(np.linalg.norm(a.position_world - truth))
            rest_err.append(np.linalg.norm(b.position_world - truth))
    assert np.median(rest_err) < 0.6 * np.median(plain_err)
    # without a stamp nothing is averaged (the calibration's single frames)
    np.testing.assert_array_equal(run_stereo(rest, bgr, disparity).position_world,
                                  run_stereo(plain, bgr, disparity).position_world)
    # a ball carried at 15 cm/s: each frame as it comes
    moving = StereoTracker(BALL, TrackerParams(center_offset_m=OFFSET_M, rest_average=True))
    for k in range(10):
        c = centre + np.array([0.015 * k, 0.0, 0.0])
        b_img, d_img = stereo_frame(c)
        b = moving.process(b_img, d_img, F_PX, BASELINE_M, STEREO_INTR.cx, STEREO_INTR.cy, D_MIN, D_MAX,
                           WORLD_T_OPTICAL, stamp_s=0.1 * k)
        if k >= 3:
            np.testing.assert_array_equal(b.position_world, run_stereo(plain, b_img, d_img).position_world)
    assert load_tracker_params("stereo")["ball"].rest_average
    assert not any(p.rest_average for name, p in load_tracker_params("stereo").items() if name != "ball")


def test_stereo_depth_scale_multiplies_the_points():
    """A baseline that the driver believes 3 % too long reads every point 3 % too far; the
    calibrated depth scale brings it back."""
    bgr, disparity = stereo_frame()
    plain = run_stereo(StereoTracker(BALL, TrackerParams()), bgr, disparity, pose=np.eye(4))
    long_baseline = run_stereo(StereoTracker(BALL, TrackerParams()), bgr, disparity, pose=np.eye(4),
                               baseline_m=BASELINE_M * 1.03)
    corrected = run_stereo(StereoTracker(BALL, TrackerParams(), depth_scale=1.0 / 1.03), bgr, disparity,
                           pose=np.eye(4), baseline_m=BASELINE_M * 1.03)
    np.testing.assert_allclose(long_baseline.position_optical, 1.03 * plain.position_optical, rtol=1e-9)
    np.testing.assert_allclose(corrected.position_optical, plain.position_optical, rtol=1e-9)
    with pytest.raises(ConfigError, match="depth_scale"):
        StereoTracker(BALL, TrackerParams(), depth_scale=3.0)


def test_stereo_takes_stereo_image_procs_dialect():
    """min_disparity 0 and the invalid pixels at -1: the same estimate as with 0 for invalid."""
    centre = np.array([0.02, 0.01, 0.30])
    bgr, disparity = stereo_frame(centre)
    tracker = StereoTracker(BALL, TrackerParams(center_offset_m=OFFSET_M))
    driver = np.where(disparity > 0.0, disparity, -1.0).astype(np.float32)
    ours, theirs = run_stereo(tracker, bgr, disparity), run_stereo(tracker, bgr, driver, min_disparity=0.0)
    assert isinstance(ours, Detection) and isinstance(theirs, Detection)
    np.testing.assert_allclose(theirs.position_optical, ours.position_optical, atol=1e-9)

def test_no_detection_reasons():
    tracker = KinectTracker(BALL, TrackerParams())
    bgr, depth_mm = kinect_frame()

    def reason(*args):
        result = tracker.process(*args)
        assert isinstance(result, NoDetection) and result.reason in NO_DETECTION_REASONS and result.detail
        return result.reason

    grey = np.full_like(bgr, 90)
    assert reason(grey, depth_mm, KINECT_INTR, np.eye(4)) == "empty_mask"
    assert reason(bgr, np.zeros_like(depth_mm), KINECT_INTR, np.eye(4)) == "no_valid_depth"
    nan_depth = np.full(depth_mm.shape, np.nan, np.float32)
    assert reason(bgr, nan_depth, KINECT_INTR, np.eye(4)) == "no_valid_depth"
    few = np.zeros_like(depth_mm)
    v, u = np.nonzero((bgr == RED_BGR).all(-1))
    few[v[:5], u[:5]] = 1500
    assert reason(bgr, few, KINECT_INTR, np.eye(4)) == "too_few_points"
    # enough points, but spread so that no depth window holds min_points of them
    spread = np.zeros_like(depth_mm)
    spread[v[:30], u[:30]] = 1000 + 100 * np.arange(30)
    assert reason(bgr, spread, KINECT_INTR, np.eye(4)) == "too_few_points"


@pytest.mark.parametrize("case", ["depth_shape", "depth_dtype", "bgr_2d", "bgr_float", "bgr_none",
                                  "pose_nan", "pose_shape", "pose_text", "intr_size", "intr_none"])
def test_kinect_bad_input(case):
    bgr, depth_mm = kinect_frame()
    args = dict(bgr=bgr, depth_mm=depth_mm, intr=KINECT_INTR, world_T_optical=np.eye(4))
    bad_pose = np.eye(4)
    bad_pose[0, 3] = np.nan
    args.update({
        "depth_shape": dict(depth_mm=depth_mm[:-1]),
        "depth_dtype": dict(depth_mm=depth_mm.astype(np.int32)),
        "bgr_2d": dict(bgr=bgr[..., 0]),
        "bgr_float": dict(bgr=bgr.astype(np.float32)),
        "bgr_none": dict(bgr=None),
        "pose_nan": dict(world_T_optical=bad_pose),
        "pose_shape": dict(world_T_optical=np.eye(4)[:3]),
        "pose_text": dict(world_T_optical="identity"),
        "intr_size": dict(intr=PinholeIntrinsics(640, 480, 365.0, 365.0, 320.0, 240.0)),
        "intr_none": dict(intr=None),
    }[case])
    result = KinectTracker(BALL, TrackerParams()).process(**args)
    assert isinstance(result, NoDetection) and result.reason == "bad_input", result


def test_stereo_no_detection_reasons_and_bad_input():
    tracker = StereoTracker(BALL, TrackerParams())
    bgr, disparity = stereo_frame()
    assert run_stereo(tracker, np.full_like(bgr, 90), disparity).reason == "empty_mask"
    assert run_stereo(tracker, bgr, np.zeros_like(disparity)).reason == "no_valid_depth"
    assert run_stereo(tracker, bgr, np.full_like(disparity, np.nan)).reason == "no_valid_depth"
    too_far = np.where(disparity > 0, F_PX * BASELINE_M / 0.6, 0).astype(np.float32)
    assert run_stereo(tracker, bgr, too_far).reason == "no_valid_depth"
    for overrides in (dict(f_px=0.0), dict(baseline_m=np.nan), dict(min_disparity=D_MAX, max_disparity=D_MIN),
                      dict(cx=None), dict(cy=np.inf)):
        assert run_stereo(tracker, bgr, disparity, **overrides).reason == "bad_input", overrides
    assert run_stereo(tracker, bgr, disparity.astype(np.uint16)).reason == "bad_input"
    assert run_stereo(tracker, bgr, disparity[:, :-1]).reason == "bad_input"
    assert run_stereo(tracker, bgr, disparity, pose=np.full((4, 4), np.nan)).reason == "bad_input"


def test_no_detection_reason_vocabulary():
    with pytest.raises(ValueError):
        NoDetection("lost", "not a reason")


# ----------------------------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------------------------

def test_tracker_params_from_dict():
    p = TrackerParams.from_dict({"min_points": 20, "center_offset_m": 0.02, "stereo": {"center_offset_m": 0.03}})
    assert p.for_sensor("kinect") == TrackerParams(min_points=20, center_offset_m=0.02)
    assert p.for_sensor("stereo") == TrackerParams(min_points=20, center_offset_m=0.03)
    assert StereoTracker(BALL, p).params.center_offset_m == 0.03
    assert KinectTracker(BALL, p).params.center_offset_m == 0.02
    assert TrackerParams.from_dict(None) == TrackerParams()
    with pytest.raises(ConfigError, match="unknown key 'center_offset'"):
        TrackerParams.from_dict({"center_offset": 0.02}, "targets.trackers.ball")
    with pytest.raises(ConfigError, match="stereo: unknown key 'radius'"):
        TrackerParams.from_dict({"stereo": {"radius": 0.04}})
    for bad in ({"min_points": 0}, {"min_points": 2.5}, {"robust": "yes"}, {"depth_window_m": 0.0},
                {"center_offset_m": "x"}, {"center_offset_m": float("nan")}, {"stereo": 3}):
        with pytest.raises(ConfigError):
            TrackerParams.from_dict(bad)


def test_targets_yaml_has_tracker_params_for_every_profile():
    cfg = load_config("targets")
    for sensor in ("kinect", "stereo"):
        params = load_tracker_params(sensor, cfg)
        assert set(params) == set(PROFILES)
    assert load_tracker_params("kinect", cfg)["ball"].center_offset_m == pytest.approx(OFFSET_M, abs=0.001)
    missing = {"profiles": cfg["profiles"], "trackers": {k: v for k, v in cfg["trackers"].items() if k != "cube"}}
    with pytest.raises(ConfigError, match="cube"):
        load_tracker_params("kinect", missing)
    extra = {"profiles": cfg["profiles"], "trackers": {**cfg["trackers"], "duck": {}}}
    with pytest.raises(ConfigError, match="duck"):
        load_tracker_params("kinect", extra)


# ----------------------------------------------------------------------------------------------
# view frustum
# ----------------------------------------------------------------------------------------------

EINH = Frustum.from_intrinsics(STEREO_INTR, 0.20, 0.40)
HALF_H = math.radians(22.5)
HALF_V = math.atan(240.0 / STEREO_INTR.fx)


def test_frustum_from_intrinsics():
    assert EINH.hfov_rad == pytest.approx(math.radians(45.0))
    assert EINH.vfov_rad == pytest.approx(2 * HALF_V)
    off = Frustum.from_intrinsics(PinholeIntrinsics(100, 80, 50.0, 50.0, 30.0, 39.5), 0.1, 1.0)
    assert off.hfov_rad == pytest.approx(2 * math.atan(30.5 / 50.0))   # the narrower side
    with pytest.raises(ValueError):
        Frustum(0.0, 0.5, 0.2, 0.4)
    with pytest.raises(ValueError):
        Frustum(0.5, 0.5, 0.4, 0.2)


def test_frustum_signed_distance_inside():
    assert EINH.signed_distance((0.0, 0.0, 0.30)) == pytest.approx(0.30 * math.sin(HALF_V))  # top/bottom
    assert EINH.signed_distance((0.0, 0.0, 0.21)) == pytest.approx(0.01)                    # near plane
    assert EINH.signed_distance((0.0, 0.0, 0.38)) == pytest.approx(0.02)                    # far plane
    # a point 1 cm inside the right side plane (x = z tan(half_h)) along its normal
    n_right = np.array([-math.cos(HALF_H), 0.0, math.sin(HALF_H)])     # inward normal
    on_side = np.array([0.30 * math.tan(HALF_H), 0.0, 0.30])
    assert EINH.signed_distance(on_side + 0.01 * n_right) == pytest.approx(0.01)
    assert EINH.signed_distance((0.0, 0.0, 0.30)) > 0.05
    assert EINH.signed_distance((0.0, 0.0, 0.23)) <= 0.05


def test_frustum_signed_distance_on_the_boundary_and_outside():
    on_side = np.array([0.30 * math.tan(HALF_H), 0.0, 0.30])
    assert EINH.signed_distance(on_side) == pytest.approx(0.0, abs=1e-12)
    assert EINH.signed_distance((0.0, 0.0, 0.20)) == pytest.approx(0.0, abs=1e-12)
    assert EINH.signed_distance((0.0, 0.0, 0.40)) == pytest.approx(0.0, abs=1e-12)
    n_right = np.array([-math.cos(HALF_H), 0.0, math.sin(HALF_H)])
    assert EINH.signed_distance(on_side - 0.02 * n_right) == pytest.approx(-0.02)
    assert EINH.signed_distance((0.0, 0.0, 0.10)) == pytest.approx(-0.10)
    assert EINH.signed_distance((0.0, 0.0, 0.55)) == pytest.approx(-0.15)
    assert EINH.signed_distance((0.0, 0.0, -0.3)) < -0.4                              # behind
    assert EINH.signed_distance((0.0, 0.2, 0.30)) < 0.0                               # below
    assert EINH.signed_distance((np.nan, 0.0, 0.3)) == -math.inf
    assert EINH.signed_distance((0.0, 0.0, 0.10)) <= 0.0
    with pytest.raises(ValueError):
        EINH.signed_distance((0.0, 0.3))


# ----------------------------------------------------------------------------------------------
# simulator frames (a few renders)
# ----------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sim():
    """An 'idle'-like scene (the demonstrator holding the ball), rendered by the simulator's own
    camera pipeline with its noise models."""
    from hybrid_vs.kinematics import load_ur_model
    from hybrid_vs.sim.rendering import CameraRenderer, WorldSpec
    from hybrid_vs.sim.simulation import HOLD_OFFSET, camera_specs
    from hybrid_vs.sim.world import SimWorld

    sim_cfg = load_config("sim")
    specs = camera_specs(sim_cfg)
    world = SimWorld("touch", list(load_ur_model().joint_names), ["ball"], sim_cfg["mount_error"],
                     int(sim_cfg["seed"]), float(sim_cfg["physics_dt"]), -0.75, sim_cfg["person"])
    world.set_arm(load_config("scenarios")["defaults"]["home_q"])
    renderer = CameraRenderer(WorldSpec({}), specs, int(sim_cfg["seed"]), world=world)
    yield world, renderer, {s.name: s for s in specs}, HOLD_OFFSET["ball"]
    world.close()


def test_kinects_find_the_ball_in_simulator_frames(sim):
    world, renderer, specs, hold = sim
    ball = np.array([0.15, 0.0, 0.60])
    world.place("ball", ball)
    world.pose_person(ball + np.asarray(hold))
    tracker = KinectTracker(BALL, TrackerParams.from_dict(load_config("targets")["trackers"]["ball"]))
    errors = {}
    for name in ("kinect1", "kinect2", "kinect3", "kinect4"):
        pose = world.kinect_pose(name)               # the TRUE pose
        frame = renderer.render(name, pose, None, 0.0)
        result = tracker.process(frame.bgr, frame.depth_mm, specs[name].intrinsics, pose)
        if isinstance(result, Detection):
            errors[name] = float(np.linalg.norm(result.position_world - ball))
    assert len(errors) >= 3, errors
    assert max(errors.values()) < 0.030, errors


def test_stereo_finds_the_ball_in_a_simulator_frame(sim):
    world, renderer, specs, _ = sim
    pose = world.stereo_pose()                       # the TRUE pose
    ball = transform_points(pose, np.array([[0.02, -0.01, 0.30]]))[0]
    world.place("ball", ball)
    frame = renderer.render("stereo", pose, None, 0.0)
    model = renderer.models["stereo"]
    # the offset that calibration measured on the glossy ball (this is the ideal world's cell)
    measured = load_calibration(shipped_calibration_file("ideal")).center_offset("stereo", "ball")
    tracker = StereoTracker(BALL, with_measured_offset(
        TrackerParams.from_dict(load_config("targets")["trackers"]["ball"]), "stereo", measured))
    intr = specs["stereo"].intrinsics
    result = tracker.process(frame.bgr, frame.disparity, model.f_px, model.baseline_m, intr.cx, intr.cy,
                             model.min_disparity, model.max_disparity, pose)
    assert isinstance(result, Detection), result
    assert np.linalg.norm(result.position_world - ball) < 0.010
    assert EINH.signed_distance(result.position_optical) > 0.05


def test_a_target_beyond_the_stereo_range_with_the_tool_bleeding_into_it_is_not_the_tool():
    """The ball beyond the range, its depth valid only on a strip next to something nearer (the
    tool's disparity spread over its pixels): with min_depth_fraction the tracker refuses it
    (it would report the strip, at the tool's depth); inside the range it is found as before."""
    bgr, disparity = stereo_frame()
    params = TrackerParams(min_depth_fraction=0.25)
    found = run_stereo(StereoTracker(BALL, params), bgr, disparity)
    assert isinstance(found, Detection)
    bled = np.zeros_like(disparity)
    cols = np.flatnonzero(disparity.any(axis=0))
    strip = cols[: max(1, len(cols) // 10)]          # the blob's leftmost tenth, at the tool's 0.27 m
    bled[:, strip] = np.where(disparity[:, strip] > 0, F_PX * BASELINE_M / 0.27, 0.0)
    assert isinstance(run_stereo(StereoTracker(BALL, TrackerParams()), bgr, bled), Detection)   # the old way
    refused = run_stereo(StereoTracker(BALL, params), bgr, bled)
    assert isinstance(refused, NoDetection) and refused.reason == "little_depth", refused
    with pytest.raises(ConfigError, match="min_depth_fraction"):
        TrackerParams(min_depth_fraction=1.5)
