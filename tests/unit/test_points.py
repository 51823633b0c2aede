"""Tests of hybrid_vs.perception.points: back-projection of depth and disparity images and the
centroids."""
from __future__ import annotations

import numpy as np
import pytest
from synthetic import pixel_grid, sphere_depth_m

from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.points import (
    CentroidParams,
    centroid,
    densest_depth_window,
    mask_roi,
    points_from_depth,
    points_from_disparity,
    robust_centroid,
    target_centroid,
)

INTR = PinholeIntrinsics(160, 120, 150.0, 140.0, 77.3, 61.8)   # off-centre, non-square pixels
F_PX, BASELINE_M = 869.1, 0.06


def plane_depth_m(intr, normal, offset_m):
    """Depth z (m) of the plane n.p = offset seen through every pixel."""
    u, v = pixel_grid(intr)
    rx, ry = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
    n = np.asarray(normal, float)
    return offset_m / (n[0] * rx + n[1] * ry + n[2])


def test_plane_back_projection_recovers_the_plane():
    normal = np.array([0.2, -0.3, 1.0])
    normal /= np.linalg.norm(normal)
    z = plane_depth_m(INTR, normal, 1.3)
    mask = np.zeros(z.shape, np.uint8)
    mask[20:90, 30:140] = 255
    pts = points_from_depth((z * 1000.0).astype(np.float32), mask, INTR)
    assert pts.shape == (70 * 110, 3) and pts.dtype == np.float64
    np.testing.assert_allclose(pts @ normal, 1.3, atol=1e-5)
    # row-major order: the first point is pixel (u, v) = (30, 20)
    expected = INTR.backproject(30.0, 20.0, z[20, 30])
    np.testing.assert_allclose(pts[0], expected, atol=1e-6)


def test_uint16_sphere_points_lie_on_the_sphere():
    centre, radius = np.array([0.05, -0.03, 1.2]), 0.1
    z = sphere_depth_m(INTR, centre, radius)
    depth_mm = np.where(np.isfinite(z), np.rint(z * 1000.0), 0).astype(np.uint16)
    pts = points_from_depth(depth_mm, depth_mm > 0, INTR)
    assert len(pts) == int((depth_mm > 0).sum()) > 100
    dist = np.linalg.norm(pts - centre, axis=1)
    assert np.abs(dist - radius).max() < 0.002       # mm rounding (and grazing rays at the rim)
    assert np.median(np.abs(dist - radius)) < 0.0005


def test_zero_nan_and_unmasked_depths_are_dropped():
    depth = np.full((INTR.height, INTR.width), 1500.0, np.float32)
    mask = np.zeros(depth.shape, bool)
    mask[10:20, 10:20] = True
    depth[10, 10:15] = 0.0
    depth[11, 10:13] = np.nan
    depth[12, 10] = np.inf
    depth[13, 10] = -5.0
    depth[50, 50] = 0.0                                 # outside the mask: irrelevant
    pts = points_from_depth(depth, mask, INTR)
    assert len(pts) == 100 - 5 - 3 - 1 - 1
    assert np.all(np.isfinite(pts)) and np.allclose(pts[:, 2], 1.5)
    as_u16 = np.where(np.isfinite(depth) & (depth > 0), depth, 0).astype(np.uint16)
    assert len(points_from_depth(as_u16, mask.astype(np.uint8) * 255, INTR)) == len(pts)


def test_empty_mask_and_shape_checks():
    depth = np.full((INTR.height, INTR.width), 1000, np.uint16)
    assert points_from_depth(depth, np.zeros(depth.shape, np.uint8), INTR).shape == (0, 3)
    with pytest.raises(ValueError):
        points_from_depth(depth[:-1], np.zeros(depth.shape, np.uint8), INTR)
    with pytest.raises(ValueError):
        points_from_depth(depth, np.zeros((3, 3), np.uint8), INTR)
    with pytest.raises(ValueError):
        points_from_depth(depth.astype(np.int32), np.ones(depth.shape, np.uint8), INTR)
    with pytest.raises(ValueError):
        points_from_depth(depth, np.ones(depth.shape, np.float32), INTR)


def test_mask_roi():
    mask = np.zeros((30, 40), np.uint8)
    assert mask_roi(mask) is None
    mask[5, 7] = 1
    mask[12, 20] = 255
    assert mask_roi(mask) == (slice(5, 13), slice(7, 21))
    assert mask_roi(mask > 0) == (slice(5, 13), slice(7, 21))


def test_disparity_round_trip():
    intr = PinholeIntrinsics.from_fov(720, 480, np.radians(45.0))
    centre, radius = np.array([0.02, 0.01, 0.30]), 0.04
    z = sphere_depth_m(intr, centre, radius)
    disparity = np.where(np.isfinite(z), F_PX * BASELINE_M / z, 0.0).astype(np.float32)
    mask = disparity > 0
    lo, hi = F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20
    pts = points_from_disparity(disparity, mask, F_PX, BASELINE_M, intr.cx, intr.cy, lo, hi)
    assert len(pts) == int(mask.sum())
    v, u = np.nonzero(mask)
    expected = intr.backproject(u, v, z[v, u])
    np.testing.assert_allclose(pts, expected, atol=2e-6)   # float32 disparity


def test_invalid_disparities_are_dropped():
    ft = F_PX * BASELINE_M
    lo, hi = ft / 0.40, ft / 0.20
    disp = np.full((20, 30), ft / 0.3, np.float32)
    disp[0, :5] = 0.0
    disp[1, :4] = np.nan
    disp[2, :3] = ft / 0.5          # too far
    disp[3, :2] = ft / 0.1          # too near
    disp[4, 0] = -1.0
    disp[5, 0] = np.float32(lo)     # the limits themselves (float32 of float64 limits) are valid
    disp[5, 1] = np.float32(hi)
    pts = points_from_disparity(disp, np.ones(disp.shape, bool), F_PX, BASELINE_M, 15.0, 10.0, lo, hi)
    assert len(pts) == 600 - 5 - 4 - 3 - 2 - 1
    assert np.all((pts[:, 2] >= 0.2 - 1e-6) & (pts[:, 2] <= 0.4 + 1e-6))
    # float32 rounding of a level at a limit stays valid; a real step beyond it does not
    edge = np.array([[lo * (1 - 1e-7), hi * (1 + 1e-7), lo * (1 - 1e-3), hi * (1 + 1e-3)]])
    pts = points_from_disparity(edge, np.ones(edge.shape, bool), F_PX, BASELINE_M, 0.0, 0.0, lo, hi)
    np.testing.assert_allclose(pts[:, 2], [0.4, 0.2], rtol=1e-6)


@pytest.mark.parametrize("kwargs", [dict(f_px=0.0), dict(baseline_m=-0.06), dict(min_disparity=-1.0),
                                    dict(min_disparity=200.0, max_disparity=100.0), dict(cx=np.nan)])
def test_disparity_bad_parameters_raise(kwargs):
    args = dict(f_px=F_PX, baseline_m=BASELINE_M, cx=1.0, cy=1.0, min_disparity=100.0, max_disparity=200.0)
    args.update(kwargs)
    with pytest.raises(ValueError):
        points_from_disparity(np.zeros((4, 4), np.float32), np.ones((4, 4), bool), **args)


def test_disparity_shape_and_dtype_checks():
    with pytest.raises(ValueError):
        points_from_disparity(np.zeros((4, 4), np.uint16), np.ones((4, 4), bool), F_PX, BASELINE_M, 1, 1, 100, 200)
    with pytest.raises(ValueError):
        points_from_disparity(np.zeros((4, 4), np.float32), np.ones((4, 5), bool), F_PX, BASELINE_M, 1, 1, 100, 200)


# ----------------------------------------------------------------------------------------------
# centroids
# ----------------------------------------------------------------------------------------------

def test_plain_centroid():
    pts = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 2.0], [np.nan, 0.0, 1.0]])
    np.testing.assert_allclose(centroid(pts, 3), [1 / 3, 1 / 3, 4 / 3])
    assert centroid(pts, 4) is None                  # the NaN row does not count
    assert centroid(np.zeros((0, 3)), 1) is None
    with pytest.raises(ValueError):
        centroid(np.zeros((5, 2)), 1)


def test_robust_centroid_drops_background_and_multipath():
    rng = np.random.default_rng(0)
    surface = np.column_stack([rng.uniform(-0.03, 0.03, (200, 2)), rng.uniform(1.50, 1.54, 200)])
    background = np.column_stack([rng.uniform(-0.04, 0.04, (60, 2)), rng.uniform(2.4, 2.6, 60)])
    multipath = surface[:30] * [1, 1, 1.06]           # 6 % longer
    pts = np.vstack([surface, background, multipath])
    truth = surface.mean(axis=0)
    plain = centroid(pts, 15)
    robust = robust_centroid(pts, 15, depth_window_m=0.05)
    assert np.linalg.norm(plain - truth) > 0.1
    assert np.linalg.norm(robust - truth) < 0.002
    pos, n = target_centroid(pts, CentroidParams(15, True, 0.05))
    np.testing.assert_allclose(pos, robust)
    assert n == 200
    pos, n = target_centroid(pts, CentroidParams(15, False, 0.05))
    np.testing.assert_allclose(pos, plain)
    assert n == len(pts)


def test_robust_centroid_min_points_after_rejection():
    pts = np.vstack([np.tile([0.0, 0.0, 1.0], (10, 1)), np.tile([0.0, 0.0, 3.0], (12, 1))])
    pos, n = target_centroid(pts, CentroidParams(15, True, 0.05))
    assert pos is None and n == 12
    assert robust_centroid(pts, 12, 0.05)[2] == pytest.approx(3.0)


def test_densest_depth_window():
    z = np.array([1.00, 1.01, 1.02, 2.00, 2.005, 2.01, 2.02, 5.0])
    np.testing.assert_array_equal(densest_depth_window(z, 0.05), [0, 0, 0, 1, 1, 1, 1, 0])
    # equally full windows: the nearest
    np.testing.assert_array_equal(densest_depth_window(np.array([1.0, 1.01, 2.0, 2.01]), 0.05), [1, 1, 0, 0])
    # everything within one window
    assert densest_depth_window(np.array([1.0, 1.02]), 0.05).all()
    assert densest_depth_window(np.zeros(0), 0.05).shape == (0,)
    with pytest.raises(ValueError):
        densest_depth_window(z, 0.0)


def test_centroid_params_checks():
    with pytest.raises(ValueError):
        CentroidParams(min_points=0)
    with pytest.raises(ValueError):
        CentroidParams(depth_window_m=-0.1)


def test_disparity_with_a_zero_minimum_drops_the_invalid_pixels():
    """stereo_image_proc's dialect: min_disparity 0 and invalid pixels -1; 0 is no match either."""
    d = np.array([[-1.0, 0.0, 150.0, 300.0]], np.float32)
    pts = points_from_disparity(d, np.ones(d.shape, bool), F_PX, BASELINE_M, 0.0, 0.0, 0.0, 310.0)
    np.testing.assert_allclose(pts[:, 2], [F_PX * BASELINE_M / 150.0, F_PX * BASELINE_M / 300.0])
