"""The real cell's error sources: their configuration, and what each does where it acts."""
import math

import numpy as np
import pytest
from conftest import paper_sim_config

from hybrid_vs.calibration.io import Calibration, nominal_calibration
from hybrid_vs.config import ConfigError
from hybrid_vs.description import workcell_urdf
from hybrid_vs.kinematics import IKSolver, load_ur_model
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.trackers import TrackerParams, with_measured_offset
from hybrid_vs.sim.arm_truth import ArmResponse, deviate_joints, draw_joint_deviations, quantise_joints
from hybrid_vs.sim.errors import SOURCES, active_errors, stream_rng, validate_errors, with_world
from hybrid_vs.sim.kinect_model import KinectDepthModel, KinectErrors, KinectNoiseParams
from hybrid_vs.sim.rendering import CameraSpec, ImageErrors
from hybrid_vs.sim.stereo_model import StereoDisparityModel, StereoErrors, StereoParams
from hybrid_vs.urdf_chain import UrdfModel

KINECT = PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
STEREO_SHAPE = (480, 720)
NAMES = list(load_ur_model().joint_names)


# ------------------------------------------------------------------------------ configuration

def test_config_lists_every_source_with_where_it_comes_from():
    cfg = paper_sim_config()
    assert cfg["world"] == "paper"
    assert set(cfg["errors"]) == set(SOURCES)
    assert all(len(spec["source"]) > 20 for spec in cfg["errors"].values())
    assert set(active_errors(cfg)) == {n for n, s in cfg["errors"].items() if s.get("enabled", True)}


def test_the_ideal_world_has_none_and_each_source_switches_off():
    cfg = paper_sim_config()
    assert active_errors(with_world(cfg, "ideal")) == {}
    off = with_world(cfg, None, ("kinect_wiggling", "arm_response"))
    assert "kinect_wiggling" not in active_errors(off) and "arm_response" not in active_errors(off)
    assert "kinect_multipath" in active_errors(off)
    assert cfg["errors"]["kinect_wiggling"].get("enabled", True)     # the copy, not the config, changed
    with pytest.raises(ConfigError, match="no source 'wobble'"):
        with_world(cfg, None, ("wobble",))


@pytest.mark.parametrize("world, errors, message", [
    ("real", {}, "sim.world"),
    ("paper", {"wobble": {"enabled": True, "source": "x"}}, "unknown key 'wobble'"),
    ("paper", {"lighting": {"gain_amplitude": 0.1, "period_s": 40.0, "frame_sigma": 0.01}}, "lighting.source"),
    ("paper", {"lighting": {"gain_amplitude": 0.1, "period_s": 40.0, "source": "x"}}, "missing 'frame_sigma'"),
    ("paper", {"lighting": {"gain_amplitude": 0.9, "period_s": 40.0, "frame_sigma": 0.0, "source": "x"}},
     "gain_amplitude"),
    ("paper", {"ball_yields": {"enabled": "yes", "source": "x"}}, "enabled"),
])
def test_bad_error_config_names_the_key(world, errors, message):
    with pytest.raises(ConfigError, match=message):
        validate_errors(world, errors)


def test_streams_are_independent_and_repeatable():
    a = stream_rng(7, "kinect_wiggling", 1).random(4)
    assert np.array_equal(a, stream_rng(7, "kinect_wiggling", 1).random(4))
    assert not np.array_equal(a, stream_rng(7, "kinect_wiggling", 2).random(4))
    assert not np.array_equal(a, stream_rng(7, "lighting", 1).random(4))
    assert not np.array_equal(a, stream_rng(8, "kinect_wiggling", 1).random(4))


# ------------------------------------------------------------------------------ the arm

def test_the_arm_as_built_differs_from_its_model_by_millimetres():
    params = paper_sim_config()["errors"]["arm_kinematics"]
    dev = draw_joint_deviations(21, NAMES, params)
    assert dev == draw_joint_deviations(21, NAMES, params) and dev != draw_joint_deviations(22, NAMES, params)
    nominal = IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")
    built = IKSolver(UrdfModel.from_string(deviate_joints(workcell_urdf("touch"), dev)), "world", "tip",
                     consistency_tolerance=math.inf)
    rng = np.random.default_rng(0)
    errors = [np.linalg.norm(nominal.fk(q)[:3, 3] - built.fk(q)[:3, 3])
              for q in rng.uniform(-1.5, 1.5, (20, 6))]
    assert 0.3e-3 < np.median(errors) < 15e-3      # ur_calibration: "in the magnitude of centimeters" at most
    with pytest.raises(ValueError, match="disagrees with the DH table"):
        IKSolver(UrdfModel.from_string(deviate_joints(workcell_urdf("touch"), dev)), "world", "tip")


def test_arm_response_delays_then_lags():
    resp = ArmResponse(np.zeros(6), 0.004, latency_s=0.016, lag_s=0.034)
    target = np.ones(6)
    qs = [resp.step(target)[0][0] for _ in range(200)]
    assert qs[3] == 0.0 and qs[4] > 0.0                   # four steps of latency
    # first order: 63 % of the way one time constant after the delay
    assert qs[4 + round(0.034 / 0.004)] == pytest.approx(1 - math.exp(-1), abs=0.05)
    assert qs[-1] == pytest.approx(1.0, abs=1e-3)
    resp.reset(np.full(6, 2.0))
    assert resp.step(np.full(6, 2.0))[0][0] == 2.0


def test_joint_states_are_rounded_to_the_encoder_step():
    q = np.array([0.123456789, -1.0, 0.5, 2.0, -2.5, 3.0])
    r = quantise_joints(q, 2.4e-5)
    assert np.abs(r - q).max() <= 1.2e-5 + 1e-12
    assert np.allclose(np.round(r / 2.4e-5), r / 2.4e-5)
    assert np.array_equal(quantise_joints(q, 0.0), q)


# ------------------------------------------------------------------------------ Kinect

def kinect(errors: KinectErrors, seed=0) -> KinectDepthModel:
    return KinectDepthModel(KINECT, KinectNoiseParams(systematic_enabled=False), np.random.default_rng(seed), errors)


def flat(z: float) -> np.ndarray:
    return np.full((KINECT.height, KINECT.width), z, np.float32)


def test_kinect_wiggling_is_harmonic_in_distance():
    e = KinectErrors(wiggling_amplitude_m=0.003, wiggling_period_m=0.47, wiggling_phase_rad=0.3)
    for z in (1.5, 2.0, 2.4):
        got = kinect(e).apply(flat(z)).astype(float)
        ideal = kinect(KinectErrors()).apply(flat(z)).astype(float)
        bias_mm = np.mean(got[got > 0]) - np.mean(ideal[ideal > 0])
        assert bias_mm == pytest.approx(3.0 * math.sin(2 * math.pi * z / 0.47 + 0.3), abs=0.5)


def test_kinect_correlated_noise_does_not_average_out_over_a_blob():
    def blob_means(errors):
        m = kinect(errors, seed=3)
        means = []
        for _ in range(30):
            d = m.apply(flat(2.0)).astype(float)[190:230, 230:280]     # about a ball at 2 m
            means.append(d[d > 0].mean())
        return np.std(means)
    iid = blob_means(KinectErrors())
    correlated = blob_means(KinectErrors(correlated_gain=1.0, correlated_px=24))
    assert iid < 0.2 and correlated > 5 * iid


def test_kinect_dark_surfaces_read_farther():
    e = KinectErrors(dark_bias_m=0.006)
    grey = np.full((KINECT.height, KINECT.width, 3), 255, np.uint8)
    grey[:, :256] = 60
    params = KinectNoiseParams(systematic_enabled=False, dark_dropout_prob=0.0)
    d = KinectDepthModel(KINECT, params, np.random.default_rng(1), e).apply(flat(2.0), grey).astype(float)
    dark, white = d[:, 20:236], d[:, 276:]
    assert dark[dark > 0].mean() - white[white > 0].mean() == pytest.approx(6.0 * (1 - 60 / 255), abs=1.0)


def test_kinect_multipath_pushes_the_far_side_of_a_concave_corner():
    z = flat(2.0)
    z[:, :200] = 1.6                         # a nearer wall on the left: the far floor beside it is a corner
    e = KinectErrors(multipath_gain=0.03, multipath_window_px=31)
    got = kinect(e).apply(z).astype(float)
    ideal = kinect(KinectErrors()).apply(z).astype(float)
    near_corner = (slice(50, 370), slice(205, 215))
    far_away = (slice(50, 370), slice(400, 500))
    assert np.mean(got[near_corner]) - np.mean(ideal[near_corner]) > 2.0
    assert abs(np.mean(got[far_away]) - np.mean(ideal[far_away])) < 0.3


# ------------------------------------------------------------------------------ stereo

def stereo(errors: StereoErrors, seed=0) -> StereoDisparityModel:
    return StereoDisparityModel(StereoParams(f_px=360.0 / math.tan(math.radians(22.5)), dropout_prob=0.0),
                                np.random.default_rng(seed), errors)


def test_block_matching_snaps_a_patch_to_one_plane():
    m_iid = stereo(StereoErrors())
    m_block = stereo(StereoErrors(block_px=15, pixel_noise_std=0.05))
    between = float(m_iid.plane_depths_m[10] + 0.4 * m_iid.params.plane_step_m)
    z = np.full(STEREO_SHAPE, between, np.float32)

    def patch_spread(m):
        d = m.apply(z)
        patches = [d[r:r + 7, c:c + 7] for r in range(0, 470, 40) for c in range(0, 710, 40)]
        return np.mean([len(np.unique(p)) > 1 for p in patches])

    assert patch_spread(m_iid) > 0.9        # per-pixel noise: every patch straddles two planes
    assert patch_spread(m_block) < 0.7      # blocks: many patches sit on one plane


def test_edge_fattening_spreads_the_nearer_disparity():
    z = np.full(STEREO_SHAPE, np.inf, np.float32)          # nothing behind (out of range)
    z[:, 300:420] = 0.3
    plain = stereo(StereoErrors()).apply(z)
    fat = stereo(StereoErrors(fattening_px=7)).apply(z)
    def width(d):
        return (d[240] > 0).sum()
    assert width(fat) - width(plain) == pytest.approx(14, abs=2)


def test_specular_false_matches_read_glossy_pixels_nearer_in_some_frames():
    # a sphere of radius 4 cm at 0.3 m, the light straight behind the camera
    intr = PinholeIntrinsics.from_fov(720, 480, math.radians(45.0))
    u, v = np.meshgrid(np.arange(720), np.arange(480))
    rx, ry = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
    a = rx ** 2 + ry ** 2 + 1.0
    b = -2 * 0.3
    disc = b * b - 4 * a * (0.09 - 0.04 ** 2)
    z = np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf).astype(np.float32)
    glossy = np.isfinite(z)
    e = StereoErrors(specular_on_prob=0.5, specular_peak_bias_m=0.02, specular_exponent=20.0)
    m = stereo(e, seed=4)
    base = stereo(StereoErrors(), seed=4)
    shifts = []
    for _ in range(20):
        got = m.disparity_to_z(m.apply(z, None, glossy, intr, np.array([0.0, 0.0, -1.0])))
        ref = base.disparity_to_z(base.apply(z, None, glossy, intr, np.array([0.0, 0.0, -1.0])))
        centre = (slice(230, 250), slice(350, 370))
        shifts.append(np.mean(ref[centre][ref[centre] > 0]) - np.mean(got[centre][got[centre] > 0]))
    on = np.array(shifts) > 0.005
    assert 0.2 < on.mean() < 0.8                              # intermittent
    assert np.max(shifts) == pytest.approx(0.02, abs=0.008)   # up to the peak, at the highlight


# ------------------------------------------------------------------------------ images

def test_registration_shifts_the_colour_and_lighting_scales_it():
    errors = {"kinect_registration": {"sigma_px": 0.5},
              "lighting": {"gain_amplitude": 0.1, "period_s": 40.0, "frame_sigma": 0.0}}
    spec = CameraSpec("kinect1", "kinect", 0, KINECT, 0.3, 6.0, 0.0, {}, errors)
    img = ImageErrors(spec, 21, 1)
    assert np.any(np.abs(img.shift_px) > 0.01) and np.all(np.abs(img.shift_px) < 2.5)
    bgr = np.zeros((KINECT.height, KINECT.width, 3), np.uint8)
    bgr[:, 256:] = 200
    out = img.apply(bgr, 10.0)
    gain = img.gain(10.0)
    assert 0.9 <= gain <= 1.1
    assert out[200, 400, 0] == pytest.approx(200 * gain, abs=1)
    edge = np.argmax(out[200, :, 0] > 100 * gain)
    assert abs(edge - (256 + img.shift_px[0])) <= 1.0
    ideal = ImageErrors(CameraSpec("kinect1", "kinect", 0, KINECT, 0.3, 6.0, 0.0, {}, {}), 21, 1)
    assert ideal.apply(bgr, 10.0) is bgr


# ------------------------------------------------------------------------------ calibration

def test_measured_centre_offsets_round_trip_and_replace_the_configured_one():
    cal = nominal_calibration()
    cal.center_offsets_m = {"stereo": {"ball": 0.0448}}
    back = Calibration.from_dict(cal.to_dict())
    assert back.center_offset("stereo", "ball") == pytest.approx(0.0448)
    assert back.center_offset("kinect", "ball") is None
    params = TrackerParams.from_dict({"center_offset_m": 0.0267, "stereo": {"center_offset_m": 0.03}})
    assert with_measured_offset(params, "stereo", 0.0448).center_offset_m == pytest.approx(0.0448)
    assert with_measured_offset(params, "stereo", None).center_offset_m == pytest.approx(0.03)
    assert with_measured_offset(params, "kinect", None).center_offset_m == pytest.approx(0.0267)
    bad = cal.to_dict()
    bad["center_offsets_m"] = {"stereo": {"ball": "far"}}
    with pytest.raises(ConfigError, match="center_offsets_m.stereo.ball"):
        Calibration.from_dict(bad)


def test_a_measured_depth_scale_round_trips_and_is_checked():
    cal = nominal_calibration()
    assert cal.depth_scale("stereo") == 1.0 and "depth_scales" not in cal.to_dict()
    cal.depth_scales = {"stereo": 1.037}
    assert Calibration.from_dict(cal.to_dict()).depth_scale("stereo") == pytest.approx(1.037)
    bad = cal.to_dict()
    bad["depth_scales"] = {"stereo": 1.6}
    with pytest.raises(ConfigError, match="depth_scales.stereo"):
        Calibration.from_dict(bad)
    bad["depth_scales"] = [1.0]
    with pytest.raises(ConfigError, match="depth_scales"):
        Calibration.from_dict(bad)


# ------------------------------------------------------------------------------ in the simulation

def test_paper_world_simulation_applies_the_arm_timing_and_hand_sources():
    from hybrid_vs.sim.simulation import Simulation
    sim = Simulation("ball", 0.25, seed=1, sim_cfg=paper_sim_config(), render_workers=0)
    try:
        held = sim.demonstrator.position(0.0)
        stamps, captures, offsets = [], [], []
        while sim.time < 1.0:
            out = sim.step()
            if out.joint_state is not None:
                res = sim.errors["joint_state_noise"]["resolution_rad"]
                assert np.allclose(np.round(out.joint_state.positions / res) * res, out.joint_state.positions)
            for f in out.frames:
                stamps.append(f.capture_time)
                captures.append(round(f.capture_time / 0.004) * 0.004)
            offsets.append(sim.world.prop_pose("ball")[:3, 3] - held)
        # the hand trembles and drifts: millimetres, never centimetres
        spread = np.linalg.norm(np.array(offsets) - np.mean(offsets, axis=0), axis=1)
        assert 1e-5 < spread.max() < 0.01
        # frame stamps are off the capture instants (which fall on physics steps)
        assert np.abs(np.array(stamps) - np.array(captures)).max() > 1e-4
        # the arm as built: the true tip is off the nominal one
        assert 1e-4 < np.linalg.norm(sim.true_tip_position() - sim.tip_position(sim.q)) < 0.02
    finally:
        sim.close()


@pytest.mark.parametrize("yields", [True, False])
def test_the_ball_yields_to_the_tip_and_the_push_is_measured(yields):
    from hybrid_vs.sim import props
    from hybrid_vs.sim.simulation import Simulation
    cfg = with_world(paper_sim_config(), "ideal")
    if yields:
        cfg = with_world(cfg, "paper", tuple(s for s in SOURCES if s != "ball_yields"))
    sim = Simulation("ball", 0.25, seed=1, sim_cfg=cfg, enable_cameras=False)
    try:
        sim.step()
        tip = sim.true_tip_position()
        centre = tip + np.array([props.BALL_RADIUS_M - 0.008, 0.0, 0.0])   # 8 mm into the ball
        sim.demonstrator.waypoints = np.array([centre])
        sim.reset_push()
        for _ in range(5):
            sim.step()
        ball = sim.world.prop_pose("ball")[:3, 3]
        assert sim.push_m == pytest.approx(0.008, abs=1e-3)
        if yields:
            assert np.linalg.norm(ball - sim.true_tip_position()) == pytest.approx(props.BALL_RADIUS_M, abs=1e-4)
        else:
            assert np.linalg.norm(ball - centre) < 1e-6
        sim.reset_push()
        assert sim.push_m == 0.0
        if yields:
            # a fresh hold holds the ball where it is: it does not jump back into the tip
            sim.step()
            assert sim.push_m == 0.0
            np.testing.assert_allclose(sim.world.prop_pose("ball")[:3, 3], ball, atol=1e-9)
    finally:
        sim.close()


def test_a_carry_starts_where_the_pushed_ball_is():
    from hybrid_vs.sim import props
    from hybrid_vs.sim.demonstrator import GatedDemonstrator
    from hybrid_vs.sim.simulation import Simulation
    cfg = with_world(with_world(paper_sim_config(), "ideal"), "paper",
                     tuple(s for s in SOURCES if s != "ball_yields"))
    sim = Simulation("ball", 0.25, seed=1, sim_cfg=cfg, enable_cameras=False)
    try:
        sim.step()
        tip = sim.true_tip_position()
        centre = tip + np.array([props.BALL_RADIUS_M - 0.006, 0.0, 0.0])   # 6 mm into the ball
        far = centre + np.array([0.2, 0.0, 0.0])
        sim.demonstrator = GatedDemonstrator(np.array([centre, far]), speed_mps=0.15)
        sim.reset_push()
        for _ in range(3):
            sim.step()
        pushed = sim.world.prop_pose("ball")[:3, 3]
        assert np.linalg.norm(pushed - centre) == pytest.approx(0.006, abs=1e-3)
        sim.reset_push()
        assert sim.carry_target(1)
        sim.step()
        # the leg starts where the ball is, not at the waypoint it was pushed off
        assert np.linalg.norm(sim.world.prop_pose("ball")[:3, 3] - pushed) < 1e-3
        for _ in range(int(2.0 / sim.dt)):
            sim.step()
        np.testing.assert_allclose(sim.world.prop_pose("ball")[:3, 3], far, atol=1e-6)
    finally:
        sim.close()


def test_a_moving_body_is_where_the_colour_camera_saw_it_and_smeared():
    from hybrid_vs.sim.image_motion import image_flow, move_body_colour
    intr = KINECT
    pose = np.eye(4)
    flow = image_flow(intr, pose, np.array([0.0, 0.0, 2.0]), np.array([0.5, 0.0, 0.0]))
    assert flow == pytest.approx([365.0 * 0.5 / 2.0, 0.0], rel=1e-3)        # f v / z
    bgr = np.zeros((intr.height, intr.width, 3), np.uint8)
    seg = np.full((intr.height, intr.width), -1, np.int32)
    bgr[200:220, 240:260] = 250
    seg[200:220, 240:260] = 5
    background = np.full_like(bgr, 40)
    moved = move_body_colour(bgr, seg, 5, flow, offset_s=0.1, exposure_s=0.0, background=background)
    cols = np.nonzero(moved[210, :, 0] > 145)[0]
    assert cols.min() == pytest.approx(240 + 9.1, abs=1) and cols.max() == pytest.approx(259 + 9.1, abs=1)
    assert moved[210, 242, 0] == 40                                           # uncovered: the background
    smeared = move_body_colour(bgr, seg, 5, flow, offset_s=0.0, exposure_s=0.1, background=background)
    ramp = smeared[210, 230:270, 0].astype(int)
    assert 0 < (ramp[(ramp > 45) & (ramp < 245)]).size >= 6                   # edges spread over ~9 px
    assert move_body_colour(bgr, seg, 5, np.zeros(2), 0.1, 0.1, background) is bgr
    assert move_body_colour(bgr, seg, 6, flow, 0.1, 0.1, background) is bgr   # not in view


def test_the_walking_person_passes_through_the_lane():
    from hybrid_vs.sim.simulation import Simulation
    sim = Simulation("bullseye", 0.25, seed=1, sim_cfg=paper_sim_config(), enable_cameras=False)
    try:
        walk = sim.errors["person_walks"]
        stands = [sim.idle_pose(t)[1] for t in np.arange(0.0, 60.0, 0.05)]
        ys = np.array([s[1] for s in stands])
        assert ys.max() == pytest.approx(walk["reach_y_m"], abs=0.02)
        assert ys.min() == pytest.approx(-walk["reach_y_m"], abs=0.02)
        assert {round(s[0], 3) for s in stands} == {round(walk["lane_x_m"], 3), round(sim.idle_pose(0.0)[1][0], 3)}
        speeds = np.abs(np.diff(ys)) / 0.05
        assert speeds.max() == pytest.approx(walk["speed_mps"], rel=0.05)
    finally:
        sim.close()
