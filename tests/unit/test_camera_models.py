"""Tests of hybrid_vs.sim.camera_models: pinhole rendering in pybullet and the sensor models."""
from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest
from scipy.spatial.transform import Rotation

from hybrid_vs.sim.camera_models import (
    KinectDepthModel,
    KinectNoiseParams,
    PinholeIntrinsics,
    StereoDisparityModel,
    StereoParams,
    add_color_noise,
    depth_buffer_to_z,
    projection_matrix,
    render,
    view_matrix,
)

NEAR, FAR = 0.1, 8.0
KINECT = PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
STEREO_SHAPE = (480, 720)


def pose(rpy, xyz) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    t[:3, 3] = xyz
    return t


# a camera pose that is neither axis-aligned nor at the origin, and intrinsics with an
# off-centre principal point and non-square pixels
CAM_POSE = pose([-2.1, 0.35, 0.7], [0.3, -0.2, 1.2])
CAM_INTR = PinholeIntrinsics(320, 240, 300.0, 290.0, 141.3, 133.7)


@pytest.fixture
def client():
    cid = pybullet.connect(pybullet.DIRECT)
    yield cid
    pybullet.disconnect(cid)


def add_sphere(cid: int, center_world, radius=0.015, rgba=(1, 0, 0, 1)) -> int:
    vs = pybullet.createVisualShape(pybullet.GEOM_SPHERE, radius=radius, rgbaColor=list(rgba),
                                    physicsClientId=cid)
    return pybullet.createMultiBody(0, baseVisualShapeIndex=vs, basePosition=list(center_world),
                                    physicsClientId=cid)


def add_plane(cid: int, world_T_plane: np.ndarray, half=20.0, thickness=0.001, rgba=(1, 1, 1, 1)) -> int:
    """A thin box whose +z face is the plane z = 0 of world_T_plane."""
    vs = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=[half, half, thickness],
                                    rgbaColor=list(rgba), physicsClientId=cid)
    center = world_T_plane[:3, 3] - thickness * world_T_plane[:3, 2]
    quat = Rotation.from_matrix(world_T_plane[:3, :3]).as_quat()
    return pybullet.createMultiBody(0, baseVisualShapeIndex=vs, basePosition=center.tolist(),
                                    baseOrientation=quat.tolist(), physicsClientId=cid)


def to_world(t: np.ndarray, p_opt) -> np.ndarray:
    return (t @ np.append(np.asarray(p_opt, float), 1.0))[:3]


def centroid(mask: np.ndarray) -> np.ndarray:
    v, u = np.nonzero(mask)
    assert u.size > 10, "blob not visible"
    return np.array([u.mean(), v.mean()])


# ------------------------------------------------------------------------------- pinhole

def test_intrinsics_from_fov_and_roundtrip():
    intr = PinholeIntrinsics.from_fov(720, 480, math.radians(45.0))
    assert intr.fx == intr.fy == pytest.approx(360.0 / math.tan(math.radians(22.5)))
    assert (intr.cx, intr.cy) == (359.5, 239.5)
    assert intr.hfov_rad == pytest.approx(math.radians(45.0))
    assert np.allclose(intr.K, [[intr.fx, 0, 359.5], [0, intr.fy, 239.5], [0, 0, 1]])
    pts = np.array([[0.1, -0.2, 1.5], [-0.3, 0.05, 0.7], [0.0, 0.0, 2.0]])
    uv = intr.project(pts)
    assert np.allclose(uv[2], [intr.cx, intr.cy])
    assert np.allclose(intr.backproject(uv[:, 0], uv[:, 1], pts[:, 2]), pts)
    assert np.isnan(intr.project([0.1, 0.1, -1.0])).all()


def test_view_matrix_maps_optical_to_gl_camera():
    v = np.array(view_matrix(CAM_POSE)).reshape(4, 4, order="F")
    p_opt = np.array([0.2, -0.1, 1.7])
    gl = v @ np.append(to_world(CAM_POSE, p_opt), 1.0)
    assert np.allclose(gl[:3], [p_opt[0], -p_opt[1], -p_opt[2]])


def test_rendered_spheres_land_on_projected_pixels(client):
    points_opt = [[0.0, 0.0, 1.0], [0.18, -0.12, 1.1], [-0.25, 0.2, 1.4], [0.3, 0.22, 0.9]]
    ids = [add_sphere(client, to_world(CAM_POSE, p)) for p in points_opt]
    bgr, z, seg = render(client, CAM_INTR, CAM_POSE, NEAR, FAR, True)
    assert bgr.shape == (240, 320, 3) and bgr.dtype == np.uint8
    assert z.dtype == np.float32 and seg.dtype == np.int32
    expected = CAM_INTR.project(np.array(points_opt))
    for body, uv in zip(ids, expected):
        c = centroid(seg == body)
        assert np.linalg.norm(c - uv) < 1.0, (c, uv)
    # the colour image shows the same blob (red) where the segmentation has it
    red = (bgr[..., 2] > 100) & (bgr[..., 1] < 60)
    assert np.linalg.norm(centroid(red & (seg == ids[1])) - expected[1]) < 1.0


def test_image_orientation(client):
    """+x (right) in the optical frame is larger u, +y (down) is larger v."""
    right = add_sphere(client, to_world(CAM_POSE, [0.25, 0.0, 1.2]))
    below = add_sphere(client, to_world(CAM_POSE, [0.0, 0.2, 1.2]))
    _, _, seg = render(client, CAM_INTR, CAM_POSE, NEAR, FAR, True)
    cr, cb = centroid(seg == right), centroid(seg == below)
    assert cr[0] > CAM_INTR.cx + 40 and abs(cr[1] - CAM_INTR.cy) < 2
    assert cb[1] > CAM_INTR.cy + 40 and abs(cb[0] - CAM_INTR.cx) < 2


def test_plane_depth_to_1mm(client):
    d = 1.737
    # plane perpendicular to the optical axis, d in front of the camera
    add_plane(client, CAM_POSE @ pose([math.pi, 0, 0], [0, 0, d]))
    _, z, seg = render(client, CAM_INTR, CAM_POSE, NEAR, FAR, False)
    assert seg is None
    assert np.abs(z - d).max() < 1e-3


def test_tilted_plane_depth_per_pixel(client):
    """Every pixel's ray is the pinhole ray of intr (a half-pixel error would show here)."""
    # in the optical frame, its +z face (add_plane's plane) towards the camera
    plane_T = pose([0.5, -0.6, 0.2], [0.05, -0.03, 1.5]) @ pose([math.pi, 0, 0], [0, 0, 0])
    assert plane_T[2, 2] < 0
    add_plane(client, CAM_POSE @ plane_T)
    _, z, _ = render(client, CAM_INTR, CAM_POSE, NEAR, FAR, False)
    n, p0 = plane_T[:3, 2], plane_T[:3, 3]
    u, v = np.meshgrid(np.arange(CAM_INTR.width), np.arange(CAM_INTR.height))
    rays = np.stack([(u - CAM_INTR.cx) / CAM_INTR.fx, (v - CAM_INTR.cy) / CAM_INTR.fy,
                     np.ones_like(u, dtype=float)], axis=-1)
    z_true = (n @ p0) / (rays @ n)
    assert np.abs(z - z_true).max() < 1e-3


def test_light_direction_changes_shading(client):
    add_plane(client, CAM_POSE @ pose([math.pi, 0, 0], [0, 0, 1.0]), rgba=(0.8, 0.8, 0.8, 1))
    normal_world = -CAM_POSE[:3, 2]
    lit, _, _ = render(client, CAM_INTR, CAM_POSE, NEAR, FAR, False, light_direction=normal_world)
    grazing = np.cross(normal_world, CAM_POSE[:3, 0])
    dim, _, _ = render(client, CAM_INTR, CAM_POSE, NEAR, FAR, False, light_direction=grazing)
    assert lit.mean() > dim.mean() + 10


def test_depth_buffer_to_z_formula():
    z = np.array([0.1, 0.5, 2.0, 8.0])
    ndc = (FAR + NEAR) / (FAR - NEAR) - 2 * FAR * NEAR / ((FAR - NEAR) * z)
    out = depth_buffer_to_z(0.5 * ndc + 0.5, NEAR, FAR)
    assert out.dtype == np.float32 and np.allclose(out, z, rtol=1e-5)
    pm = np.array(projection_matrix(CAM_INTR, NEAR, FAR)).reshape(4, 4, order="F")
    assert pm[3, 2] == -1.0 and pm[0, 0] == pytest.approx(2 * CAM_INTR.fx / CAM_INTR.width)


# ------------------------------------------------------------------------------- params

@pytest.mark.parametrize("cls", [KinectNoiseParams, StereoParams])
def test_params_from_dict(cls):
    assert cls.from_dict({}) == cls()
    assert cls.from_dict(None) == cls()
    with pytest.raises(ValueError, match="no_such_knob"):
        cls.from_dict({"no_such_knob": 1.0})
    field = "edge_dropout_prob" if cls is KinectNoiseParams else "dropout_prob"
    assert getattr(cls.from_dict({field: 0.25}), field) == 0.25
    with pytest.raises(ValueError, match=field):
        cls.from_dict({field: 1.5})
    with pytest.raises(ValueError, match=field):
        cls.from_dict({field: "high"})


# ------------------------------------------------------------------------------- Kinect

def kinect(seed=0, **overrides) -> KinectDepthModel:
    return KinectDepthModel(KINECT, KinectNoiseParams.from_dict(overrides), np.random.default_rng(seed))


def flat(z: float) -> np.ndarray:
    return np.full((KINECT.height, KINECT.width), z, np.float32)


@pytest.mark.parametrize("z", [1.0, 2.0, 3.0])
def test_kinect_axial_noise_matches_fankhauser(z):
    model = kinect(1, systematic_enabled=False)
    frames = np.stack([model.apply(flat(z)) for _ in range(100)]).astype(np.float64)
    crop = (slice(10, -10), slice(10, -10))
    assert (frames[:, crop[0], crop[1]] > 0).all(), "no dropouts on a plain perpendicular plane"
    std = frames.std(axis=0, ddof=1)[crop]
    rx, ry = KINECT.ray_grid()
    theta = np.arccos(1.0 / np.sqrt(1.0 + rx ** 2 + ry ** 2))[crop]   # fronto-parallel plane
    sigma = model.params.sigma_z_mm(z, theta)
    expected = np.sqrt(sigma ** 2 + 1.0 / 12.0)                        # + 1 mm rounding
    ratio = std / expected
    assert abs(np.median(ratio) - 1.0) < 0.1
    assert np.mean(np.abs(ratio - 1.0) < 0.3) > 0.99
    assert abs(frames[:, crop[0], crop[1]].mean() - z * 1000.0) < 0.5  # unbiased without distortion


def tilted_plane(n, point) -> tuple[np.ndarray, np.ndarray]:
    """Depth image (m) of the plane through ``point`` with normal ``n`` and its incidence angle."""
    rx, ry = KINECT.ray_grid()
    rays = np.stack([rx, ry, np.ones_like(rx)], axis=-1).astype(np.float64)
    n = np.asarray(n, float) / np.linalg.norm(n)
    z = (n @ np.asarray(point, float)) / (rays @ n)
    theta = np.arccos(np.abs(rays @ n) / np.linalg.norm(rays, axis=-1))
    return z.astype(np.float32), theta


def test_kinect_axial_noise_grows_with_incidence():
    model = kinect(9, systematic_enabled=False)
    tilt = math.radians(60.0)
    z, theta = tilted_plane([math.sin(tilt), 0.0, -math.cos(tilt)], [0, 0, 1.5])
    frames = np.stack([model.apply(z) for _ in range(60)]).astype(np.float64)
    sel = (theta > math.radians(50)) & (theta < math.radians(70)) & (z < 4.0)
    sel[:10], sel[-10:], sel[:, :10], sel[:, -10:] = False, False, False, False
    assert sel.sum() > 10000 and (frames[:, sel] > 0).all()
    std = frames.std(axis=0, ddof=1)[sel]
    expected = np.sqrt(model.params.sigma_z_mm(z[sel], theta[sel]) ** 2 + 1.0 / 12.0)
    assert abs(np.median(std / expected) - 1.0) < 0.1
    assert np.mean(np.abs(std / expected - 1.0) < 0.3) > 0.98
    perpendicular = model.params.sigma_z_mm(z[sel], 0.0)
    assert np.median(std / perpendicular) > 1.3


def test_kinect_incidence_angle_from_depth():
    model = kinect()
    # plane tilted by 50 deg about the optical x axis, 1.5 m ahead
    z, truth = tilted_plane([0.0, math.sin(math.radians(50)), -math.cos(math.radians(50))], [0, 0, 1.5])
    est = model.incidence_angle(z)
    assert np.abs(est - truth)[5:-5, 5:-5].max() < math.radians(1.0)


@pytest.mark.parametrize("with_colour", [False, True])
def test_kinect_step_edge_loses_pixels_and_flies(with_colour):
    model = kinect(2, systematic_enabled=False)
    z = flat(2.0)
    z[:, :256] = 1.0
    bgr = np.full(z.shape + (3,), 180, np.uint8) if with_colour else None
    frames = np.stack([model.apply(z, bgr) for _ in range(20)])
    missing = (frames == 0).mean(axis=(0, 1))
    assert missing[254:258].min() > 0.6
    assert missing[:240].max() < 0.01 and missing[272:].max() < 0.01
    near_edge = frames[:, :, 248:264]
    flying = (near_edge > 1050) & (near_edge < 1950)
    assert flying.sum() > 0, "the over-smoothing blends fore- and background"


def test_kinect_lateral_noise_moves_edges():
    def edge_column_std(model):
        z = flat(2.0)
        z[:, :256] = 1.0
        cols = []
        for _ in range(30):
            frame = model.apply(z).astype(np.float64)
            far_side = (frame > 1500)[:, 240:272]
            cols.append(np.argmax(far_side, axis=1))        # first far pixel per row
        return np.std(np.array(cols, float), axis=0).mean()

    # without edge dropout the edge position itself is seen: std ~ lateral_sigma_px (1.6 px)
    jitter = edge_column_std(kinect(3, systematic_enabled=False, edge_dropout_prob=0.0))
    assert abs(jitter - 1.6) < 0.3 * 1.6
    still = edge_column_std(kinect(3, systematic_enabled=False, edge_dropout_prob=0.0,
                                   lateral_sigma_px=0.0))
    assert still < 0.2
    with_dropout = edge_column_std(kinect(3, systematic_enabled=False))
    assert with_dropout > 1.0


def test_kinect_small_object_is_rounded():
    model = kinect(4, systematic_enabled=False, edge_dropout_prob=0.0)
    z = flat(2.0)
    z[200:203, 300:303] = 1.0
    centre = np.array([model.apply(z)[201, 301] for _ in range(20)], float)
    assert (centre[centre > 0] > 1100).all(), "a 3x3 px object is pulled toward the background"


@pytest.mark.parametrize("hole", [0.0, np.nan])
def test_kinect_pixels_that_see_nothing_do_not_bleed(hole):
    model = kinect(13, systematic_enabled=False)
    z = flat(2.0)
    z[150:250, 200:300] = hole
    for _ in range(5):
        out = model.apply(z).astype(float)
        assert (out[158:242, 208:292] == 0).all()     # edges move by the lateral noise
        seen = out[out > 0]
        assert np.abs(seen - 2000.0).max() < 20.0
        assert (out[:140] > 0).all() and (out[260:] > 0).all()


def test_kinect_dark_pixels_drop_more():
    model = kinect(5, systematic_enabled=False)
    bgr = np.full((KINECT.height, KINECT.width, 3), 200, np.uint8)
    bgr[:, :200] = 5
    frames = np.stack([model.apply(flat(1.5), bgr) for _ in range(10)])
    dark, bright = (frames[:, 10:-10, 10:190] == 0).mean(), (frames[:, 10:-10, 210:-10] == 0).mean()
    assert dark > 0.5 and bright < 0.01


def test_kinect_glossy_dropout_and_wrong_depth():
    model = kinect(6, systematic_enabled=False)
    mask = np.zeros((KINECT.height, KINECT.width), bool)
    mask[100:200, 100:300] = True
    frames = np.stack([model.apply(flat(2.0), None, mask) for _ in range(5)]).astype(float)
    inner = frames[:, 105:195, 105:295]
    p = model.params
    assert abs((inner == 0).mean() - p.glossy_dropout_prob) < 0.03
    wrong = (inner > 2000 * 1.01).mean()
    assert 0.5 * p.glossy_outlier_prob < wrong < 1.5 * p.glossy_outlier_prob
    outside = frames[:, 250:-10, 10:-10]
    assert (outside > 0).all() and (outside < 2000 * 1.01).all()


@pytest.mark.parametrize("z", [0.3, 0.49, 4.6, 6.0, 0.0, np.nan, np.inf, -1.0])
def test_kinect_out_of_range_reads_zero(z):
    assert (kinect(7, systematic_enabled=False).apply(flat(z)) == 0).all()


def test_kinect_in_range_reads_depth():
    assert (kinect(7, systematic_enabled=False).apply(flat(4.3))[5:-5, 5:-5] > 0).all()


def test_kinect_grazing_angles_drop():
    model = kinect(8, systematic_enabled=False)

    def tilted(deg):
        return tilted_plane([math.sin(math.radians(deg)), 0.0, -math.cos(math.radians(deg))], [0, 0, 1.5])

    z80, theta = tilted(80.0)
    region = (theta > math.radians(80)) & (z80 > 0.6) & (z80 < 4.0)
    out = model.apply(np.where(z80 > 0, z80, 0).astype(np.float32))
    assert region.sum() > 1000 and (out[region] == 0).mean() > 0.99
    z40, _ = tilted(40.0)
    out = model.apply(z40)
    assert (out[10:-10, 10:-10] > 0).mean() > 0.99


def test_kinect_systematic_distortion_fixed_per_camera():
    a = kinect(11, axial_noise_gain=0.0)
    p = a.params
    assert p.depth_scale_error_min <= abs(a.depth_scale_error) <= p.depth_scale_error_max
    assert p.radial_error_min <= abs(a.radial_error) <= p.radial_error_max
    z = flat(3.0)
    first, second = a.apply(z), a.apply(z)
    assert np.array_equal(first, second)
    assert np.abs(first - 3000.0 * a.distortion_map.astype(np.float64)).max() <= 0.5 + 1e-3
    centre, corner = float(first[211, 255]), float(first[0, 0])
    assert abs(centre - 3000.0) == pytest.approx(3000.0 * abs(a.depth_scale_error), abs=1.0)
    assert abs(corner - centre) > 30.0, "several cm between centre and corner at 3 m"
    b = kinect(12, axial_noise_gain=0.0)
    assert (a.depth_scale_error, a.radial_error) != (b.depth_scale_error, b.radial_error)
    assert not np.array_equal(first, b.apply(z))
    off = kinect(11, axial_noise_gain=0.0, systematic_enabled=False)
    assert off.depth_scale_error == 0.0 and (off.apply(z)[5:-5, 5:-5] == 3000).all()


def scene_inputs():
    z = flat(2.5)
    z[100:250, 150:300] = 1.2
    z[300:, :] = 0.0
    bgr = np.full((KINECT.height, KINECT.width, 3), 150, np.uint8)
    bgr[:, 400:] = 8
    glossy = np.zeros(z.shape, bool)
    glossy[120:180, 160:220] = True
    return z, bgr, glossy


def test_kinect_dtype_determinism_and_fresh_noise():
    z, bgr, glossy = scene_inputs()
    a1, a2 = kinect(21), kinect(21)
    f1 = a1.apply(z, bgr, glossy)
    assert f1.dtype == np.uint16 and f1.shape == z.shape
    assert np.array_equal(f1, a2.apply(z, bgr, glossy))
    assert np.array_equal(a1.apply(z, bgr, glossy), a2.apply(z, bgr, glossy))
    assert not np.array_equal(a1.apply(z, bgr, glossy), f1), "each call draws fresh noise"
    assert not np.array_equal(kinect(22).apply(z, bgr, glossy), f1)
    assert (f1[310:] == 0).all()


def test_kinect_does_not_modify_inputs():
    z, bgr, glossy = scene_inputs()
    z0, bgr0, g0 = z.copy(), bgr.copy(), glossy.copy()
    kinect(23).apply(z, bgr, glossy)
    assert np.array_equal(z, z0) and np.array_equal(bgr, bgr0) and np.array_equal(glossy, g0)


# ------------------------------------------------------------------------------- stereo

def stereo(seed=0, **overrides) -> StereoDisparityModel:
    return StereoDisparityModel(StereoParams.from_dict(overrides), np.random.default_rng(seed))


def sflat(z: float) -> np.ndarray:
    return np.full(STEREO_SHAPE, z, np.float32)


def textured(seed=0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, STEREO_SHAPE + (3,), dtype=np.uint8)


def test_stereo_message_fields():
    m = stereo()
    p = m.params
    assert p.f_px == pytest.approx(360.0 / math.tan(math.radians(22.5)))
    ft = p.f_px * p.baseline_m
    assert m.min_disparity == pytest.approx(ft / 0.40) and m.max_disparity == pytest.approx(ft / 0.20)
    assert m.delta_d == pytest.approx(np.abs(np.diff(m.disparity_levels)).min(), rel=1e-5)
    assert p.plane_step_m == pytest.approx(0.2 / 29) and len(m.plane_depths_m) == 30
    assert m.disparity_to_z(np.array([0.0, ft / 0.3], np.float32)) == pytest.approx([0.0, 0.3])


def test_stereo_plane_maps_back_within_one_step():
    m = stereo(1)
    d = m.apply(sflat(0.30), textured())
    assert d.dtype == np.float32 and d.shape == STEREO_SHAPE
    valid = d > 0
    assert valid.mean() > 0.95
    assert (d[valid] >= m.min_disparity - 1e-3).all()
    z = m.disparity_to_z(d)[valid]
    assert np.abs(z - 0.30).max() <= m.params.plane_step_m + 1e-6


def test_stereo_sub_plane_noise_sometimes_one_plane_off():
    m = stereo(2)
    on_plane = float(m.plane_depths_m[10])
    z = m.disparity_to_z(m.apply(sflat(on_plane)))
    z = z[z > 0]
    off = np.abs(z - on_plane) > 0.5 * m.params.plane_step_m
    assert 0.01 < off.mean() < 0.3
    assert np.abs(z - on_plane).max() <= 1.001 * m.params.plane_step_m


def test_stereo_at_most_n_planes_levels():
    m = stereo(3)
    ramp = np.linspace(0.2, 0.4, STEREO_SHAPE[1], dtype=np.float32)
    d = m.apply(np.tile(ramp, (STEREO_SHAPE[0], 1)), textured())
    levels = np.unique(d[d > 0])
    assert 25 <= levels.size <= 30
    assert np.isin(levels, m.disparity_levels).all()


@pytest.mark.parametrize("z", [0.15, 0.5, 0.198, 0.402, 0.0, np.nan, np.inf])
def test_stereo_out_of_range_invalid(z):
    assert (stereo(4).apply(sflat(z), textured()) == 0.0).all()


def test_stereo_low_texture_drops_more():
    m = stereo(5)
    bgr = textured()
    bgr[:, :360] = 128
    d = m.apply(sflat(0.3), bgr)
    assert (d[:, 10:350] == 0).mean() > 0.5 and (d[:, 370:] == 0).mean() < 0.05


def test_stereo_glossy_bias_closer():
    m = stereo(6)
    mask = np.zeros(STEREO_SHAPE, bool)
    mask[:, :360] = True
    z = m.disparity_to_z(m.apply(sflat(0.32), textured(), mask))
    glossy, matte = z[:, :360], z[:, 360:]
    shift = matte[matte > 0].mean() - glossy[glossy > 0].mean()
    assert shift > 0.5 * m.params.glossy_bias_m
    extra_dropout = (glossy == 0).mean() - (matte == 0).mean()
    assert abs(extra_dropout - m.params.glossy_dropout_prob) < 0.05


def test_stereo_determinism():
    z = np.tile(np.linspace(0.15, 0.45, STEREO_SHAPE[1], dtype=np.float32), (STEREO_SHAPE[0], 1))
    a = stereo(7).apply(z, textured())
    assert np.array_equal(a, stereo(7).apply(z, textured()))
    assert not np.array_equal(a, stereo(8).apply(z, textured()))


# ------------------------------------------------------------------------------- colour

def test_add_color_noise():
    img = np.full((200, 300, 3), 128, np.uint8)
    noisy = add_color_noise(img, 4.0, np.random.default_rng(0))
    assert noisy.dtype == np.uint8 and noisy.shape == img.shape
    diff = noisy.astype(float) - 128
    assert abs(diff.mean()) < 0.05 and abs(diff.std() - 4.0) < 0.15
    assert np.array_equal(noisy, add_color_noise(img, 4.0, np.random.default_rng(0)))
    sat = add_color_noise(np.full((50, 50, 3), 254, np.uint8), 10.0, np.random.default_rng(1))
    assert sat.max() == 255 and (sat == 255).mean() > 0.3
    assert np.array_equal(add_color_noise(img, 0.0, np.random.default_rng(0)), img)
    wide = add_color_noise(img, 60.0, np.random.default_rng(2)).astype(float)   # int16 noise path
    assert abs(wide.std() - 60.0) < 4.0 and wide.min() == 0 and wide.max() == 255
    grey = add_color_noise(img[..., 0], 4.0, np.random.default_rng(0))
    assert grey.shape == img.shape[:2] and abs(grey.astype(float).std() - 4.0) < 0.2
