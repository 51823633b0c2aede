"""The real cell's image sources: shadows, the glossy highlight in colour, the wrist camera's
motion blur and the stereo pair's half-occlusions."""
import math

import numpy as np
import pytest
from conftest import paper_sim_config

from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.sim.errors import SOURCES, active_errors, with_world
from hybrid_vs.sim.gl_render import AMBIENT, DIFFUSE
from hybrid_vs.sim.image_motion import blur_along_flow, camera_flow
from hybrid_vs.sim.rendering import CameraSpec, ImageErrors
from hybrid_vs.sim.shadows import light_view, shade
from hybrid_vs.sim.stereo_model import StereoDisparityModel, StereoErrors, StereoParams

STEREO = PinholeIntrinsics.from_fov(720, 480, math.radians(45.0))
NEW = ("shadows", "color_specular", "stereo_motion_blur", "stereo_half_occlusion")


def only(cfg: dict, keep: tuple) -> dict:
    """``cfg`` with every error source but ``keep`` switched off."""
    return with_world(cfg, "paper", tuple(s for s in SOURCES if s not in keep))


def sphere_depth(intr: PinholeIntrinsics, centre_z_m: float = 0.3, radius_m: float = 0.04) -> np.ndarray:
    """The depth (m, inf where nothing) of a sphere on the optical axis."""
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    rx, ry = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
    a = rx ** 2 + ry ** 2 + 1.0
    b = -2.0 * centre_z_m
    disc = b * b - 4.0 * a * (centre_z_m ** 2 - radius_m ** 2)
    return np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf).astype(np.float32)


def test_the_new_sources_are_configured_and_switch_off():
    cfg = paper_sim_config()
    assert set(NEW) <= set(active_errors(cfg))
    assert not set(NEW) & set(active_errors(with_world(cfg, None, NEW)))
    assert active_errors(with_world(cfg, "ideal")) == {}


# ------------------------------------------------------------------------ stereo half-occlusion

def test_what_the_right_camera_cannot_see_has_no_disparity():
    params = StereoParams(f_px=STEREO.fx)
    z = np.full((480, 720), 0.38, np.float32)         # a wall in range
    z[:, 400:460] = 0.22                              # a post in front of it
    plain = StereoDisparityModel(params, np.random.default_rng(1)).apply(z)
    occl = StereoDisparityModel(params, np.random.default_rng(1), StereoErrors(half_occlusion=True)).apply(z)
    ft = params.f_px * params.baseline_m
    hidden = ft / 0.22 - ft / 0.38                    # px of wall left of the post the right camera misses
    row_plain, row_occl = plain[240] > 0, occl[240] > 0
    lost = np.nonzero(row_plain & ~row_occl)[0]
    assert lost.size == pytest.approx(hidden, abs=2)
    assert lost.max() < 400 and lost.min() > 400 - hidden - 2      # just left of the post
    assert row_occl[460:].mean() > 0.95 and row_occl[400:460].mean() > 0.95   # the post itself stays


def test_the_half_occlusion_keeps_a_slanted_surface():
    params = StereoParams(f_px=STEREO.fx)
    cols = np.arange(720, dtype=np.float32)
    z = np.tile(0.25 + 0.12 * cols / 719.0, (480, 1)).astype(np.float32)   # farther to the right
    m = StereoDisparityModel(params, np.random.default_rng(2))
    assert not m.half_occluded(z).any()
    assert not m.half_occluded(z[:, ::-1]).any()       # nearer to the right: the right camera sees it too


# ------------------------------------------------------------------------ wrist motion blur

def test_the_image_motion_of_a_moving_camera():
    z = np.full((480, 720), 0.5, np.float32)
    flow = camera_flow(STEREO, z, np.array([0.1, 0.0, 0.0]), np.zeros(3))
    np.testing.assert_allclose(flow[240, 360], [-STEREO.fx * 0.1 / 0.5, 0.0], rtol=1e-3, atol=0.1)
    flow = camera_flow(STEREO, z, np.zeros(3), np.array([0.0, 0.2, 0.0]))
    # turning about y: the centre moves by -f omega whatever the depth
    assert flow[int(STEREO.cy), int(STEREO.cx)] == pytest.approx([-STEREO.fx * 0.2, 0.0], abs=0.5)
    mask = np.zeros(z.shape, bool)
    mask[200:280, 300:420] = True
    flow = camera_flow(STEREO, z, np.array([0.1, 0.0, 0.0]), np.zeros(3), ((mask, np.array([0.1, 0.0, 0.0])),))
    assert np.abs(flow[240, 360]).max() < 1e-3        # a body moving with the camera stands still in it
    assert flow[100, 360, 0] == pytest.approx(-STEREO.fx * 0.1 / 0.5, rel=1e-3)


def test_the_exposure_smears_along_the_motion():
    bgr = np.zeros((480, 720, 3), np.uint8)
    bgr[:, 360:] = 200
    flow = np.zeros((480, 720, 2), np.float32)
    flow[..., 0] = 1000.0                              # px/s: 10 px over 10 ms
    smeared = blur_along_flow(bgr, flow, 0.010)
    ramp = np.nonzero((smeared[240, :, 0] > 10) & (smeared[240, :, 0] < 190))[0]
    assert ramp.size == pytest.approx(9, abs=2) and abs(ramp.mean() - 359.5) < 1.5
    assert blur_along_flow(bgr, flow * 0.01, 0.010) is bgr     # under half a pixel: nothing to do


def test_the_stereo_blurs_only_when_it_or_its_target_moves():
    cfg = only(paper_sim_config(), ("stereo_motion_blur",))
    spec = CameraSpec("stereo", "stereo", 4, STEREO, 0.05, 5.0, 0.0, errors=active_errors(cfg))
    images = ImageErrors(spec, 7, 1)
    assert images.stereo_exposure_s == cfg["errors"]["stereo_motion_blur"]["exposure_s"]
    bgr = (np.random.default_rng(0).random((480, 720, 3)) * 255).astype(np.uint8)
    z = np.full((480, 720), 0.4, np.float32)
    seg = np.full((480, 720), 3, np.int32)
    assert images.blur_own_motion(bgr, z, seg, STEREO, np.eye(4), (), None) is bgr
    moving = images.blur_own_motion(bgr, z, seg, STEREO, np.eye(4), (), (np.array([0.2, 0.0, 0.0]), np.zeros(3)))
    assert moving.std() < 0.8 * bgr.std()             # the noise texture is averaged along the smear
    carried = images.blur_own_motion(bgr, z, seg, STEREO, np.eye(4), ((3, np.zeros(3), np.array([0.0, 0.2, 0.0])),),
                                     None)
    assert carried.std() < 0.8 * bgr.std()


# ------------------------------------------------------------------------ the highlight in colour

def test_the_glossy_ball_shows_the_lamp_where_the_lobe_peaks():
    cfg = only(paper_sim_config(), ("color_specular",))
    spec = CameraSpec("stereo", "stereo", 4, STEREO, 0.05, 5.0, 0.0, errors=active_errors(cfg))
    images = ImageErrors(spec, 7, 1)
    z = sphere_depth(STEREO)
    glossy = np.isfinite(z)
    bgr = np.zeros((480, 720, 3), np.uint8)
    bgr[glossy] = (20, 20, 180)                        # a red ball
    behind_camera = np.array([0.0, 0.0, -1.0])         # toward the light, in the optical frame
    out = images.add_highlight(bgr, z, glossy, STEREO, behind_camera)
    centre = out[int(STEREO.cy), int(STEREO.cx)]
    assert centre.min() > 245                          # saturated at the lobe's centre
    rim = np.nonzero(glossy[240])[0]
    assert np.array_equal(out[240, rim[0] + 2], bgr[240, rim[0] + 2])    # the ball's edge keeps its colour
    assert np.array_equal(out[~glossy], bgr[~glossy])
    shadowed = np.zeros((480, 720), np.float32)        # the lamp does not reach it: no highlight
    assert np.array_equal(images.add_highlight(bgr, z, glossy, STEREO, behind_camera, shadowed), bgr)
    off = ImageErrors(CameraSpec("stereo", "stereo", 4, STEREO, 0.05, 5.0, 0.0), 7, 1)
    assert off.add_highlight(bgr, z, glossy, STEREO, behind_camera) is bgr


# ------------------------------------------------------------------------ shadows

def test_the_light_view_looks_down_the_light():
    light = np.array([-50.0, 30.0, 100.0]) / np.linalg.norm([-50.0, 30.0, 100.0])
    view = light_view(light, np.zeros(3), 1.3, 256)
    np.testing.assert_allclose(view.world_T_light[:3, 2], -light, atol=1e-12)
    np.testing.assert_allclose(view.world_T_light[:3, :3].T @ view.world_T_light[:3, :3], np.eye(3), atol=1e-12)
    p = np.linalg.inv(view.world_T_light) @ np.array([0.0, 0.0, 0.0, 1.0])
    assert p[2] == pytest.approx(20.0) and abs(p[0]) < 1e-9 and abs(p[1]) < 1e-9
    assert view.cell_m == pytest.approx(2.6 / 256) and view.near_m < 19.0 and view.far_m > 21.0


def test_an_occluder_above_the_floor_shadows_it_to_the_ambient_light():
    up = np.array([0.0, 0.0, 1.0])
    view = light_view(up, np.zeros(3), 1.3, 256)
    li = view.intrinsics
    # the map: the floor (z = 0) at 20 m, a 0.4 m square at 0.5 m height over the centre
    light_depth = np.full((li.height, li.width), 20.0, np.float32)
    half_px = int(0.2 * li.fx / 19.5)
    c = int(li.cx)
    light_depth[c - half_px:c + half_px, c - half_px:c + half_px] = 19.5
    # a camera 2 m above the floor, looking straight down
    intr = PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
    world_T_optical = np.eye(4)
    world_T_optical[:3, :3] = np.diag([1.0, -1.0, -1.0])
    world_T_optical[2, 3] = 2.0
    z = np.full((424, 512), 2.0, np.float32)
    bgr = np.full((424, 512, 3), 200, np.uint8)
    out, lit = shade(bgr, z, np.ones(z.shape, bool), intr, world_T_optical, view, light_depth, up)
    assert lit is not None
    expected = 200 * AMBIENT / (AMBIENT + DIFFUSE)     # the floor faces the light: n.l = 1
    assert out[212, 256, 1] == pytest.approx(expected, abs=2)
    assert out[10, 10, 1] == 200                       # far from the square: lit
    dark_cols = np.nonzero(out[212, :, 1] < 150)[0]
    assert dark_cols.size * 2.0 / 365.0 == pytest.approx(0.4, abs=0.03)   # the square's 0.4 m, on the floor
    nothing = np.full((li.height, li.width), 20.0, np.float32)
    assert shade(bgr, z, np.ones(z.shape, bool), intr, world_T_optical, view, nothing, up)[0] is bgr


def test_a_fixed_cameras_background_grid_gives_the_same_shadows():
    # a slanted floor seen from 2 m, lit from above and a little aside; a square hangs 0.5 m over
    # it in the map, and a box nearer the camera covers part of the image in this frame only
    light = np.array([0.3, 0.0, 1.0]) / np.linalg.norm([0.3, 0.0, 1.0])
    view = light_view(light, np.zeros(3), 1.3, 256)
    intr = PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
    world_T_optical = np.eye(4)
    world_T_optical[:3, :3] = np.diag([1.0, -1.0, -1.0])
    world_T_optical[2, 3] = 2.0
    v = np.arange(424, dtype=np.float32)[:, None]
    background = np.broadcast_to(2.0 + 0.3 * (v - 211.5) / 365.0, (424, 512)).astype(np.float32)
    background[:, :20] = 8.0                                    # nothing seen at the left
    z = background.copy()
    z[150:260, 300:420] = 1.4                                   # the box in front
    li = view.intrinsics
    light_depth = np.full((li.height, li.width), 20.0, np.float32)
    c = int(li.cx)
    light_depth[c - 8:c + 8, c - 30:c + 30] = 19.5
    light_depth[c + 20:c + 30, c - 5:c + 5] = 19.0
    bgr = np.full((424, 512, 3), 180, np.uint8)
    seen = z < 8.0
    from hybrid_vs.sim.shadows import FixedShadowGrid
    grid = FixedShadowGrid.of(background, background < 8.0, intr, world_T_optical, view, light)
    plain, lit_plain = shade(bgr, z, seen, intr, world_T_optical, view, light_depth, light)
    cached, lit_cached = shade(bgr, z, seen, intr, world_T_optical, view, light_depth, light, grid)
    assert lit_plain is not None and (lit_plain < 0.999).mean() > 0.01      # something is in shadow
    np.testing.assert_array_equal(cached, plain)
    np.testing.assert_array_equal(lit_cached, lit_plain)
    moved = world_T_optical.copy()
    moved[0, 3] = 0.1                                           # another pose: the grid is not used
    np.testing.assert_array_equal(shade(bgr, z, seen, intr, moved, view, light_depth, light, grid)[0],
                                  shade(bgr, z, seen, intr, moved, view, light_depth, light)[0])


@pytest.mark.slow
def test_shadows_and_highlights_are_the_same_inline_and_in_the_workers():
    from hybrid_vs.sim.simulation import Simulation
    cfg = only(paper_sim_config(), NEW)
    bare = only(paper_sim_config(), ())
    runs = {}
    for label, sim_cfg, workers in (("inline", cfg, 0), ("pooled", cfg, 2), ("bare", bare, 0)):
        sim = Simulation("idle", 0.25, seed=5, sim_cfg=sim_cfg, render_workers=workers)
        try:
            frames = {}
            while sim.time < 0.35:
                for f in sim.step().frames:
                    frames[f.camera] = f
            runs[label] = frames
        finally:
            sim.close()
    assert runs["inline"].keys() == runs["pooled"].keys()
    darker = []
    for cam in runs["inline"]:
        a, b = runs["inline"][cam].bgr.astype(int), runs["pooled"][cam].bgr.astype(int)
        assert np.mean(np.abs(a - b) > 40) < 0.01, cam
        darker.append(np.mean(runs["bare"][cam].bgr.astype(int).sum(axis=-1) - a.sum(axis=-1) > 60))
    assert max(darker) > 0.02, darker                  # something lies in a shadow


def test_the_wrist_cameras_velocity_from_two_poses():
    from hybrid_vs.sim.simulation import pose_velocity
    from hybrid_vs.transforms import rot_z
    was, now = np.eye(4), np.eye(4)
    now[:3, :3] = rot_z(0.002)
    now[:3, 3] = [0.001, 0.0, -0.0004]
    linear, angular = pose_velocity(was, now, 0.004)
    np.testing.assert_allclose(linear, [0.25, 0.0, -0.1])
    np.testing.assert_allclose(angular, [0.0, 0.0, 0.5], rtol=1e-5)
