"""A flat target's centre from its plane, a sphere's from its contour and points
(hybrid_vs.perception.surface), and in the trackers."""
from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic import disk_depth_m, sphere_depth_m

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.points import points_from_disparity
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.perception.surface import (
    circle_centre,
    contour_rays,
    depth_step,
    fit_circle,
    fit_cone,
    fit_plane,
    mask_rays,
    planar_centre,
    sphere_centre,
)
from hybrid_vs.perception.trackers import StereoTracker, TrackerParams
from hybrid_vs.transforms import rot_x, rot_y

STEREO = PinholeIntrinsics.from_fov(720, 480, math.radians(45.0))
F_PX, BASELINE_M = STEREO.fx, 0.06
PLANE_STEP_M = 0.2 / 29                  # the wrist stereo's planes, 0.20-0.40 m
RED_BGR = (10, 10, 173)
GREY_BGR = (90, 90, 90)


def tilted_disk(tilt_rad, centre=(0.01, -0.005, 0.30), radius=0.056, inner=0.0375):
    """The bulls-eye's outer red ring turned ``tilt_rad`` about the camera's y axis: its depth."""
    normal = rot_y(tilt_rad) @ np.array([0.0, 0.0, -1.0])
    return np.asarray(centre), disk_depth_m(STEREO, centre, normal, radius, inner)


def quantised_disparity(z, rng, noise_steps=0.3):
    """Disparity of depth z snapped to the wrist stereo's planes after per-pixel noise."""
    steps = np.rint((z - 0.20) / PLANE_STEP_M + rng.normal(0.0, noise_steps, z.shape))
    zq = 0.20 + steps * PLANE_STEP_M
    return np.where(np.isfinite(z), F_PX * BASELINE_M / np.where(np.isfinite(z), zq, 1.0), 0.0).astype(np.float32)


def stereo_points(z, disparity):
    mask = np.isfinite(z)
    return mask, points_from_disparity(disparity, mask, F_PX, BASELINE_M, STEREO.cx, STEREO.cy,
                                       F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20)


def test_fit_plane_recovers_the_plane_and_drops_outliers():
    rng = np.random.default_rng(3)
    normal = rot_x(0.4) @ np.array([0.0, 0.0, -1.0])
    basis = np.linalg.svd(normal[None, :])[2][1:]
    on_plane = np.array([0.0, 0.0, 0.5]) + rng.uniform(-0.05, 0.05, (400, 2)) @ basis
    points = on_plane + rng.normal(0.0, 0.0005, (400, 1)) * normal
    points[:20] += 0.05 * normal                       # an occluder in front of 5 % of it
    fit = fit_plane(points)
    assert fit is not None
    assert np.degrees(math.acos(min(1.0, abs(fit.normal @ normal)))) < 0.5
    assert fit.normal[2] < 0.0                          # faces the camera
    assert not fit.inliers[:20].any() and fit.inliers[20:].mean() > 0.95
    assert fit.rms_m < 0.001


def test_fit_plane_needs_a_plane():
    assert fit_plane(np.zeros((2, 3))) is None
    line = np.outer(np.linspace(0.0, 1.0, 30), [1.0, 2.0, 3.0])
    assert fit_plane(line) is None
    with pytest.raises(ValueError, match="fit_plane"):
        fit_plane(np.zeros((5, 2)))


def test_mask_rays_are_the_pixels_rays():
    mask = np.zeros((STEREO.height, STEREO.width), np.uint8)
    mask[10, 20] = mask[30, 5] = 1
    rays = mask_rays(mask, STEREO.fx, STEREO.fy, STEREO.cx, STEREO.cy)
    expected = [[(20 - STEREO.cx) / STEREO.fx, (10 - STEREO.cy) / STEREO.fy, 1.0],
                [(5 - STEREO.cx) / STEREO.fx, (30 - STEREO.cy) / STEREO.fy, 1.0]]
    np.testing.assert_allclose(rays, expected)
    assert mask_rays(np.zeros((4, 4), bool), 1.0, 1.0, 0.0, 0.0).shape == (0, 3)
    with pytest.raises(ValueError, match="fx, fy"):
        mask_rays(mask, 0.0, 1.0, 0.0, 0.0)


@pytest.mark.parametrize("tilt_rad", [0.25, -0.4])
def test_a_tilted_ring_s_centre_of_mass_misses_and_its_planar_centre_does_not(tilt_rad):
    """Exact depths: the plain mean moves toward the nearer side by about 3 sin(tilt) <r^2> / z;
    the plane's area-weighted centre is the ring's centre."""
    centre, z = tilted_disk(tilt_rad)
    mask = np.isfinite(z)
    rays = mask_rays(mask, STEREO.fx, STEREO.fy, STEREO.cx, STEREO.cy)
    points = rays * z[mask][:, None]
    miss_mm = 1000.0 * np.linalg.norm(points.mean(axis=0) - centre)
    fit = fit_plane(points)
    planar_mm = 1000.0 * np.linalg.norm(planar_centre(fit, rays) - centre)
    predicted_mm = 1000.0 * 3.0 * abs(math.sin(tilt_rad)) * (0.056 ** 2 + 0.0375 ** 2) / 4.0 / 0.30
    assert miss_mm > 0.6 * predicted_mm > 1.5
    assert planar_mm < 0.1


def test_the_planar_centre_is_below_the_plane_step_on_quantised_disparity():
    """The wrist stereo's 7 mm planes with 0.3 steps of noise: the centre within 1 mm, where the
    centre of mass misses by several."""
    rng = np.random.default_rng(11)
    centre, z = tilted_disk(0.3, centre=(0.0, 0.01, 0.317))
    mask, points = stereo_points(z, quantised_disparity(z, rng))
    fit = fit_plane(points)
    planar = planar_centre(fit, mask_rays(mask, F_PX, F_PX, STEREO.cx, STEREO.cy))
    assert 1000.0 * np.linalg.norm(planar - centre) < 1.0
    assert 1000.0 * np.linalg.norm(points.mean(axis=0) - centre) > 3.0


def test_a_face_on_target_keeps_the_patches_snapped_to_the_next_plane():
    """Face on, a block matcher snaps most of the disk to one plane and whole patches to the
    next; those patches carry the depth between the two planes, so the fit keeps them (the
    plain 3-sigma clip of a near-zero spread dropped them and took the majority's plane)."""
    centre, z = tilted_disk(0.0, centre=(0.0, 0.0, 0.20 + 14.3 * PLANE_STEP_M))
    mask = np.isfinite(z)
    blocks = np.random.default_rng(5).random((STEREO.height // 15 + 1, STEREO.width // 15 + 1)) < 0.12
    on = np.kron(blocks, np.ones((15, 15), bool))[:STEREO.height, :STEREO.width]   # 15 px patches, one plane on
    zq = np.where(mask, 0.20 + np.where(on, 15.0, 14.0) * PLANE_STEP_M, np.inf)
    disparity = np.where(mask, F_PX * BASELINE_M / np.where(mask, zq, 1.0), 0.0).astype(np.float32)
    _, points = stereo_points(z, disparity)
    snapped = np.isclose(points[:, 2], 0.20 + 15.0 * PLANE_STEP_M)
    assert 0.05 < snapped.mean() < 0.2
    fit = fit_plane(points)
    assert fit.inliers[snapped].all()
    expected_m = float(points[:, 2].mean())                 # between the planes, as the patches say
    assert abs(fit.offset_m / fit.normal[2] - expected_m) < 0.0005
    assert depth_step(points[:, 2]) == pytest.approx(PLANE_STEP_M, rel=1e-4)


def test_depth_step_is_a_quantiser_s_step_and_zero_for_a_fine_sensor():
    assert depth_step(np.array([0.3, 0.3, 0.31, 0.33])) == pytest.approx(0.01)
    assert depth_step(np.linspace(0.3, 0.31, 1000)) < 1e-4
    assert depth_step(np.array([0.3, 0.3])) == 0.0


def test_planar_centre_leaves_out_rays_that_miss_the_plane():
    fit = fit_plane(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 1.0]]))
    assert planar_centre(fit, np.array([[0.0, 0.0, 1.0], [50.0, 0.0, 1.0]])) == pytest.approx([0.0, 0.0, 1.0])
    assert planar_centre(fit, np.zeros((0, 3))) is None


def test_the_stereo_tracker_with_the_plane_model_finds_a_tilted_ring():
    rng = np.random.default_rng(5)
    centre, z = tilted_disk(-0.3)
    disparity = quantised_disparity(z, rng)
    bgr = np.full((STEREO.height, STEREO.width, 3), GREY_BGR, np.uint8)
    bgr[np.isfinite(z)] = RED_BGR
    profile = load_profiles()["bullseye"]

    def error_mm(surface):
        tracker = StereoTracker(profile, TrackerParams(depth_window_m=0.15, surface=surface))
        found = tracker.process(bgr, disparity, F_PX, BASELINE_M, STEREO.cx, STEREO.cy,
                                F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20, np.eye(4))
        return 1000.0 * np.linalg.norm(found.position_optical - centre)

    assert error_mm("plane") < 1.0 < 3.0 < error_mm("points")


def test_tracker_params_surface_is_checked():
    assert TrackerParams.from_dict({"surface": "plane"}).surface == "plane"
    with pytest.raises(ConfigError, match="surface"):
        TrackerParams.from_dict({"surface": "cone"})
    with pytest.raises(ConfigError, match="radius_m"):
        TrackerParams.from_dict({"surface": "sphere"})
    with pytest.raises(ConfigError, match="radius_m"):
        TrackerParams.from_dict({"surface": "sphere", "radius_m": -0.04})
    assert TrackerParams.from_dict({"surface": "sphere", "radius_m": 0.04}).radius_m == 0.04
    with pytest.raises(Exception, match="surface"):
        TrackerParams.from_dict({"surface": 3})


def test_fit_circle_ignores_an_occluder_s_edge_inside_it():
    angles = np.linspace(0.0, 2.0 * math.pi, 200, endpoint=False)
    outer = np.column_stack([np.cos(angles), np.sin(angles)]) * 0.05 + [0.01, -0.02]
    kept = outer[(angles < 1.3 * math.pi) | (angles > 1.7 * math.pi)]      # a bar hides the bottom
    bar = np.column_stack([np.full(30, 0.01), np.linspace(-0.065, -0.03, 30)])
    centre, radius, inliers = fit_circle(np.vstack([kept, bar]))
    np.testing.assert_allclose(centre, [0.01, -0.02], atol=1e-6)
    assert radius == pytest.approx(0.05)
    assert not inliers[len(kept):].any()
    assert fit_circle(kept[:5]) is None


def test_the_circle_model_finds_a_ring_that_a_bar_partly_hides():
    """A vertical bar (the pointer) in front of the ring's bottom: the area-weighted centre moves
    up, the circle through the outer contour does not."""
    rng = np.random.default_rng(7)
    centre, z = tilted_disk(0.2)
    v, u = np.mgrid[0:STEREO.height, 0:STEREO.width]
    centre_px = STEREO.fx * centre[:2] / centre[2] + [STEREO.cx, STEREO.cy]
    bar = (np.abs(u - centre_px[0]) < 20) & (v > centre_px[1])
    z = np.where(bar, np.nan, z)
    mask, points = stereo_points(z, quantised_disparity(z, rng))
    fit = fit_plane(points)
    planar = planar_centre(fit, mask_rays(mask, F_PX, F_PX, STEREO.cx, STEREO.cy))
    circle = circle_centre(fit, contour_rays(mask, F_PX, F_PX, STEREO.cx, STEREO.cy))
    assert 1000.0 * np.linalg.norm(circle - centre) < 1.0
    assert 1000.0 * np.linalg.norm(planar - centre) > 2.0


def test_contour_rays_leave_out_the_image_border():
    mask = np.zeros((40, 60), np.uint8)
    mask[10:30, 0:20] = 1                     # a blob cut by the image's left edge
    rays = contour_rays(mask, 100.0, 100.0, 0.0, 0.0)
    u = rays[:, 0] * 100.0
    assert len(rays) > 0 and u.min() >= 1.0 - 1e-9
    assert contour_rays(np.zeros((5, 5), np.uint8), 1.0, 1.0, 0.0, 0.0).shape == (0, 3)


def test_a_flat_target_s_offset_is_along_its_normal():
    """The ring 4 mm behind the face that the tool touches, seen 0.3 rad off its normal: an
    offset along the plane's normal lands on the face's centre; along the ray it would miss by
    4 sin(0.3) = 1.2 mm sideways."""
    rng = np.random.default_rng(2)
    face, _ = tilted_disk(0.3)
    normal = rot_y(0.3) @ np.array([0.0, 0.0, -1.0])            # toward the camera
    ring_centre = face - 0.004 * normal
    _, z = tilted_disk(0.3, centre=tuple(ring_centre))
    disparity = quantised_disparity(z, rng)
    bgr = np.full((STEREO.height, STEREO.width, 3), GREY_BGR, np.uint8)
    bgr[np.isfinite(z)] = RED_BGR
    tracker = StereoTracker(load_profiles()["bullseye"],
                            TrackerParams(depth_window_m=0.15, surface="circle", center_offset_m=-0.004))
    found = tracker.process(bgr, disparity, F_PX, BASELINE_M, STEREO.cx, STEREO.cy,
                            F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20, np.eye(4))
    assert 1000.0 * np.linalg.norm(found.position_optical - face) < 0.6
    along_ray = ring_centre - 0.004 * ring_centre / np.linalg.norm(ring_centre)
    assert 1000.0 * np.linalg.norm(along_ray - face) > 1.0


# ----------------------------------------------------------------------------------------------
# the sphere model
# ----------------------------------------------------------------------------------------------

BALL_RADIUS_M = 0.04


def cone_rays(axis, half_angle, angles):
    """Unit rays at ``half_angle`` about the unit ``axis``, at ``angles`` round it."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    e1 = np.cross(a, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return (math.cos(half_angle) * a + math.sin(half_angle)
            * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2))


def test_fit_cone_ignores_an_occluder_s_edge_inside_it():
    axis = np.array([0.08, -0.05, 1.0]) / np.linalg.norm([0.08, -0.05, 1.0])
    angles = np.linspace(0.0, 2.0 * math.pi, 240, endpoint=False)
    kept = angles[(angles < 1.2 * math.pi) | (angles > 1.8 * math.pi)]      # a bar hides a quarter
    outer = cone_rays(axis, 0.12, kept)
    inner = cone_rays(axis, 0.06, np.linspace(1.2 * math.pi, 1.8 * math.pi, 40))   # the bar's edge
    found_axis, half_angle, inliers = fit_cone(np.vstack([outer, inner]) * 3.0)     # length does not matter
    np.testing.assert_allclose(found_axis, axis, atol=1e-9)
    assert half_angle == pytest.approx(0.12)
    assert inliers[:len(outer)].all() and not inliers[len(outer):].any()
    assert fit_cone(outer[:5]) is None


def ball_frame(centre, hidden=None):
    """A sphere of BALL_RADIUS_M at ``centre`` (optical, m) seen by the wrist stereo, quantised:
    (mask, points, contour rays); ``hidden`` (H, W) bool: pixels left out of its blob."""
    z = sphere_depth_m(STEREO, centre, BALL_RADIUS_M)
    if hidden is not None:
        z = np.where(hidden, np.nan, z)
    mask, points = stereo_points(z, quantised_disparity(z, np.random.default_rng(3)))
    return mask, points, contour_rays(mask, F_PX, F_PX, STEREO.cx, STEREO.cy)


def ball_image(centre):
    """The wrist stereo's colour image and quantised disparity of a red sphere of BALL_RADIUS_M."""
    z = sphere_depth_m(STEREO, centre, BALL_RADIUS_M)
    bgr = np.full((STEREO.height, STEREO.width, 3), GREY_BGR, np.uint8)
    bgr[np.isfinite(z)] = RED_BGR
    return bgr, quantised_disparity(z, np.random.default_rng(4))


def test_sphere_centre_of_a_whole_ball():
    centre = np.array([0.03, -0.02, 0.33])
    _, points, rays = ball_frame(centre)
    found, axis = sphere_centre(points, rays, BALL_RADIUS_M)
    assert 1000.0 * np.linalg.norm(found - centre) < 1.0
    np.testing.assert_allclose(axis, centre / np.linalg.norm(centre), atol=2e-3)
    with pytest.raises(ValueError, match="radius_m"):
        sphere_centre(points, rays, 0.0)
    assert sphere_centre(points[:0], rays, BALL_RADIUS_M) is None


@pytest.mark.parametrize("what", ["bar", "highlight"])
def test_the_sphere_model_finds_a_ball_that_is_partly_hidden(what):
    """A vertical bar (the touch tool) in front of the ball's right side, or a highlight over its
    upper left that leaves those pixels out of its colour: the centre of mass of what is left
    moves away (by several mm), the sphere model's centre does not."""
    centre = np.array([0.01, 0.01, 0.33])
    u, v = np.mgrid[0:STEREO.height, 0:STEREO.width][::-1]
    cu, cv = STEREO.fx * centre[:2] / centre[2] + [STEREO.cx, STEREO.cy]
    radius_px = STEREO.fx * BALL_RADIUS_M / centre[2]
    if what == "bar":
        hidden = np.abs(u - (cu + 0.7 * radius_px)) < 0.35 * radius_px
    else:
        hidden = np.hypot(u - (cu - 0.45 * radius_px), v - (cv - 0.45 * radius_px)) < 0.4 * radius_px
    mask, points, rays = ball_frame(centre, hidden)
    found, _ = sphere_centre(points, rays, BALL_RADIUS_M)
    assert 1000.0 * np.linalg.norm(found - centre) < 1.5
    mean = points.mean(axis=0)
    of_mass = mean + (2.0 * BALL_RADIUS_M / 3.0) * mean / np.linalg.norm(mean)
    assert 1000.0 * np.linalg.norm(of_mass - centre) > 3.0


def test_the_stereo_tracker_with_the_sphere_model():
    centre = np.array([0.02, 0.01, 0.30])
    bgr, disparity = ball_image(centre)
    offset = 0.012                                          # a glossy surface read this much nearer
    tracker = StereoTracker(load_profiles()["ball"], TrackerParams(surface="sphere", radius_m=BALL_RADIUS_M,
                                                                   center_offset_m=offset))
    found = tracker.process(bgr, disparity, F_PX, BASELINE_M, STEREO.cx, STEREO.cy,
                            F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20, np.eye(4))
    ray = centre / np.linalg.norm(centre)
    error = found.position_optical - centre
    assert 1000.0 * (error @ ray) == pytest.approx(1000.0 * offset, abs=1.0)     # the offset is along the ray
    assert 1000.0 * np.linalg.norm(error - (error @ ray) * ray) < 0.5


def test_the_sphere_model_without_a_contour_falls_back_to_the_cap_s_centroid(monkeypatch):
    """Where no cone fits (too few contour points), the centre is the visible cap's centroid moved
    2r/3 along the ray, and the sensor's offset on top, not the centroid with the offset alone."""
    from hybrid_vs.perception import trackers
    centre = np.array([0.02, 0.01, 0.30])
    bgr, disparity = ball_image(centre)
    monkeypatch.setattr(trackers, "sphere_centre", lambda *a: None)
    tracker = StereoTracker(load_profiles()["ball"], TrackerParams(surface="sphere", radius_m=BALL_RADIUS_M))
    found = tracker.process(bgr, disparity, F_PX, BASELINE_M, STEREO.cx, STEREO.cy,
                            F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20, np.eye(4))
    assert 1000.0 * np.linalg.norm(found.position_optical - centre) < 4.0   # 2r/3 is the orthographic value


def test_a_sphere_tracker_s_radius_is_the_goal_s():
    """config/targets.yaml's sphere radii are config/replanner.yaml's goals' (one ball)."""
    goals = load_config("replanner")["goals"]
    spheres = [(name, kind, params.radius_m)
               for name, spec in load_config("targets")["trackers"].items()
               for kind, params in (("kinect", TrackerParams.from_dict(spec).for_sensor("kinect")),
                                    ("stereo", TrackerParams.from_dict(spec).for_sensor("stereo")))
               if params.surface == "sphere"]
    assert ("ball", "stereo", goals["ball"]["radius_m"]) in spheres
    for name, _kind, radius in spheres:
        assert radius == goals[name]["radius_m"]
