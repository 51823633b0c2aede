"""Tests of the Kinects' depth correction: the model (hybrid_vs.perception.depth_correction), its
fit with the poses (hybrid_vs.calibration.bundle), its place in calibration.yaml and in the
Kinect tracker."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synthetic import sphere_depth_m

from hybrid_vs.calibration.bundle import BundleParams, fit_kinects
from hybrid_vs.calibration.io import load_calibration, save_calibration, shipped_calibration_file
from hybrid_vs.calibration.procedure import KinectObservations, board_pose, calibration_params, solve_kinects
from hybrid_vs.calibration.solve import AprilGridDetection, fit_sphere_on_ray
from hybrid_vs.config import ConfigError
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.depth_correction import NO_CORRECTION, DepthCorrection
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.perception.trackers import Detection, KinectTracker, TrackerParams
from hybrid_vs.transforms import invert, make_transform

KINECT_INTR = PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
RADIUS_M = 0.05


def read_as(points: np.ndarray, corr: DepthCorrection) -> np.ndarray:
    """What a camera with this depth bias reads for true points (the model's forward side)."""
    return points * corr.factor(points)[:, None]


def test_identity_and_apply_undo_the_bias():
    pts = np.array([[0.3, -0.2, 2.0], [0.0, 0.0, 1.0], [-0.9, 0.6, 2.5]])
    assert NO_CORRECTION.is_identity
    np.testing.assert_array_equal(NO_CORRECTION.apply(pts), pts)
    corr = DepthCorrection(scale=0.01, radial=-0.03)
    read = read_as(pts, corr)
    assert not np.allclose(read, pts)
    np.testing.assert_allclose(corr.apply(read), pts, atol=1e-12)
    # a point scaled along its ray keeps its image coordinates
    np.testing.assert_allclose(read[:, :2] / read[:, 2:], pts[:, :2] / pts[:, 2:], atol=1e-12)
    assert corr.factor(pts[1:2])[0] == pytest.approx(1.01)


def test_the_centre_correction_matches_a_fit_to_the_corrected_surface():
    """A sphere read with a depth bias, fitted, then corrected, lands where the sphere is."""
    centre = np.array([0.45, -0.3, 2.2])
    z = sphere_depth_m(KINECT_INTR, centre, RADIUS_M)
    v, u = np.nonzero(np.isfinite(z))
    pts = np.stack([(u - KINECT_INTR.cx) / KINECT_INTR.fx * z[v, u], (v - KINECT_INTR.cy) / KINECT_INTR.fy * z[v, u],
                    z[v, u]], axis=1)
    corr = DepthCorrection(scale=0.012, radial=0.04)
    ray = centre / np.linalg.norm(centre)
    read_fit = fit_sphere_on_ray(read_as(pts, corr), RADIUS_M, ray)
    assert np.linalg.norm(read_fit.centre - centre) > 0.02            # the bias is worth removing
    fixed = corr.apply_to_centre(read_fit.centre, RADIUS_M)
    assert np.linalg.norm(fixed - centre) < 0.001
    np.testing.assert_array_equal(NO_CORRECTION.apply_to_centre(centre, RADIUS_M), centre)


@pytest.mark.parametrize("bad", [{"scale": "x"}, {"scale": float("nan")}, {"radial": 0.5}, {"shift": 0.1}, [0.1]])
def test_a_bad_correction_in_a_file_is_refused(bad):
    with pytest.raises(ConfigError):
        DepthCorrection.from_dict(bad, "depth_corrections.kinect2")


def test_calibration_file_round_trip(tmp_path):
    cal = dataclasses.replace(load_calibration(shipped_calibration_file()),
                              depth_corrections={"kinect1": DepthCorrection(0.004, -0.02)})
    save_calibration(cal, tmp_path / "c.yaml")
    back = load_calibration(tmp_path / "c.yaml")
    assert back.depth_correction("kinect1") == DepthCorrection(0.004, -0.02)
    assert back.depth_correction("kinect3").is_identity          # none measured: none applied
    text = (tmp_path / "c.yaml").read_text()
    (tmp_path / "bad.yaml").write_text(text.replace("radial: -0.02", "radial: -2.0"))
    with pytest.raises(ConfigError, match="depth_corrections.kinect1"):
        load_calibration(tmp_path / "bad.yaml")


def test_kinect_tracker_applies_the_correction():
    centre = np.array([0.35, 0.25, 2.0])
    corr = DepthCorrection(scale=0.01, radial=0.05)
    z = sphere_depth_m(KINECT_INTR, centre, 0.04)
    hit = np.isfinite(z)
    v, u = np.nonzero(hit)
    r2 = ((u - KINECT_INTR.cx) / KINECT_INTR.fx) ** 2 + ((v - KINECT_INTR.cy) / KINECT_INTR.fy) ** 2
    depth_m = np.full(z.shape, 3.0)
    depth_m[v, u] = z[v, u] * (1.0 + corr.scale + corr.radial * r2)
    depth_mm = np.rint(depth_m * 1000.0).astype(np.uint16)
    bgr = np.full(z.shape + (3,), 90, np.uint8)
    bgr[hit] = (10, 10, 173)
    tracker = KinectTracker(load_profiles()["ball"], TrackerParams(center_offset_m=2.0 * 0.04 / 3.0))
    plain = tracker.process(bgr, depth_mm, KINECT_INTR, np.eye(4))
    fixed = tracker.process(bgr, depth_mm, KINECT_INTR, np.eye(4), corr)
    assert isinstance(plain, Detection) and isinstance(fixed, Detection)
    assert np.linalg.norm(plain.position_world - centre) > 0.02
    assert np.linalg.norm(fixed.position_world - centre) < 0.003


# ----------------------------------------------------------------------------------------------
# the bundle fit on a synthetic cell: four Kinects at the corners, each with its own depth bias
# ----------------------------------------------------------------------------------------------

def _cell(rng):
    world_T = {}
    for i, (x, y) in enumerate(((1.1, 1.1), (-1.1, 1.1), (-1.1, -1.1), (1.1, -1.1))):
        pos = np.array([x, y, 1.3])
        forward = np.array([0.1, 0.0, 0.45]) - pos
        z = forward / np.linalg.norm(forward)                       # optical: z forward, x right, y down
        x_axis = np.cross(z, (0.0, 0.0, 1.0))
        x_axis /= np.linalg.norm(x_axis)
        world_T[f"kinect{i + 1}"] = make_transform(np.column_stack((x_axis, np.cross(z, x_axis), z)), pos)
    truth_corr = {n: DepthCorrection(float(rng.uniform(-0.013, 0.013)), float(rng.uniform(-0.05, 0.05)))
                  for n in world_T}
    locations = rng.uniform((-0.5, -0.6, 0.25), (0.6, 0.6, 0.95), size=(24, 3))
    centres = {}
    for n, T in world_T.items():
        c = (invert(T) @ np.c_[locations, np.ones(len(locations))].T).T[:, :3]
        ray = c / np.linalg.norm(c, axis=1, keepdims=True)
        f = truth_corr[n].factor(c)[:, None]
        read = (c - RADIUS_M * ray) * f + RADIUS_M * ray + rng.normal(0.0, 0.001, c.shape)
        uv = KINECT_INTR.project(c)
        outside = (~np.isfinite(uv[:, 0]) | (uv[:, 0] < 0) | (uv[:, 0] > KINECT_INTR.width)
                   | (uv[:, 1] < 0) | (uv[:, 1] > KINECT_INTR.height))
        read[outside] = np.nan
        centres[n] = read
    world_T_board = make_transform(np.eye(3), (0.0, 0.0, 0.005))
    boards = {n: invert(T) @ world_T_board for n, T in world_T.items()}
    return world_T, truth_corr, locations, centres, boards, world_T_board


def _perturbed(T, rng, metres=0.02, rad=0.01):
    axis = rng.normal(size=3)
    d = make_transform(np.eye(3), rng.normal(0.0, metres / 2, 3))
    d[:3, :3] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * rad).as_matrix()
    return T @ d


def test_bundle_recovers_poses_and_corrections():
    rng = np.random.default_rng(3)
    world_T, truth_corr, locations, centres, boards, world_T_board = _cell(rng)
    start = {n: _perturbed(T, rng) for n, T in world_T.items()}
    fit = fit_kinects(centres, start, boards, world_T_board, RADIUS_M)
    for n, T in world_T.items():
        assert np.linalg.norm(fit.world_T_optical[n][:3, 3] - T[:3, 3]) < 0.004, n
        assert fit.corrections[n].scale == pytest.approx(truth_corr[n].scale, abs=0.0015), n
        assert fit.corrections[n].radial == pytest.approx(truth_corr[n].radial, abs=0.006), n
        assert fit.rms_m(n) < 0.003
    seen = np.isfinite(fit.locations_world[:, 0])
    assert seen.sum() >= 20
    assert np.max(np.linalg.norm(fit.locations_world[seen] - locations[seen], axis=1)) < 0.004


def test_bundle_drops_a_gross_sighting_and_needs_the_board():
    rng = np.random.default_rng(5)
    world_T, _truth, _locations, centres, boards, world_T_board = _cell(rng)
    k = int(np.flatnonzero(np.isfinite(centres["kinect2"][:, 0]))[0])
    centres["kinect2"][k] += (0.0, 0.0, 0.15)                       # the marker half occluded, say
    fit = fit_kinects(centres, world_T, boards, world_T_board, RADIUS_M)
    assert np.isnan(fit.residuals_m["kinect2"][k])
    assert np.nanmax(np.concatenate(list(fit.residuals_m.values()))) < BundleParams().outlier_m
    with pytest.raises(ValueError, match="AprilGrid"):
        fit_kinects(centres, world_T, {n: None for n in boards}, world_T_board, RADIUS_M)


@pytest.mark.parametrize("registration", ["rigid", "bundle"])
def test_the_procedure_writes_corrections_only_for_the_bundle(registration):
    rng = np.random.default_rng(11)
    world_T, truth_corr, locations, centres, boards, world_T_board = _cell(rng)
    params = calibration_params(registration=registration)
    world_T_board = board_pose(params)
    detections = {n: AprilGridDetection(invert(T) @ world_T_board, 36, 144, 0.1) for n, T in world_T.items()}
    obs = KinectObservations(detections, locations, centres, {n: {} for n in world_T})
    results, _board, world_T_ref = solve_kinects(obs, params)
    np.testing.assert_allclose(world_T_ref, world_T["kinect1"], atol=1e-9)   # the AprilGrid's
    corrections = {n: r.depth_correction for n, r in results.items()}
    if registration == "rigid":
        assert all(c.is_identity for c in corrections.values())
        assert max(np.linalg.norm(results[n].world_T_optical[:3, 3] - T[:3, 3]) for n, T in world_T.items()) > 0.01
    else:
        for n, T in world_T.items():
            assert np.linalg.norm(results[n].world_T_optical[:3, 3] - T[:3, 3]) < 0.004, n
            assert corrections[n].radial == pytest.approx(truth_corr[n].radial, abs=0.006), n
            assert results[n].residual_m < 0.003
        assert {n for n, c in corrections.items() if not c.is_identity} == set(world_T)
