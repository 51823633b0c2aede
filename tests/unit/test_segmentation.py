"""Tests of hybrid_vs.perception.segmentation and of the profiles in config/targets.yaml:
synthetic images (hit, miss, largest blob, min_area, bad input), the cropped segmentation of the
trackers, and the profiles on a few simulator renders."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pybullet
import pytest

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.perception.segmentation import LabProfile, Segmentation, load_profiles, segment, threshold_lab

PROFILES = load_profiles()
RED_PROFILE = LabProfile("red", (25, 170, 158), (125, 255, 255), open_px=3, close_px=5, min_area_px=15)

# Base colours (rgb 0..1) of the props (hybrid_vs.sim.props, calibration_props) and what must never
# match: TinyRenderer shades a colour by a factor of about 0.6 (ambient) to 1.0 (lit).
TARGET_RGB = {
    "ball": (0.85, 0.05, 0.05),
    "bullseye": (0.85, 0.05, 0.05),
    "mouth": (0.60, 0.0, 0.12),
    "glove": (0.95, 0.45, 0.70),
    "palm": (0.10, 0.25, 0.90),
    "cube": (0.10, 0.75, 0.15),
    "marker": (1.0, 0.5, 0.05),
}
NEVER_RGB = {
    "skin": (0.85, 0.70, 0.60),
    "shirt": (0.20, 0.35, 0.55),
    "trousers": (0.15, 0.15, 0.20),
    "table": (0.55, 0.45, 0.35),
    "cardboard": (0.72, 0.58, 0.40),
    "smiley_face": (0.98, 0.85, 0.10),
    "white": (0.95, 0.95, 0.95),
    "gantry": (0.3, 0.3, 0.32),
    "tool": (0.75, 0.75, 0.78),
}
SHADES = (0.6, 0.7, 0.8, 0.9, 1.0)
# Targets whose colours are allowed to overlap (never in the same scenario).
SHARED = {frozenset(("ball", "bullseye")), frozenset(("ball", "mouth")), frozenset(("bullseye", "mouth"))}


def bgr_of(rgb, shade=1.0) -> tuple[int, int, int]:
    r, g, b = (int(round(min(1.0, c * shade) * 255)) for c in rgb)
    return b, g, r


def disk_image(shape=(240, 320), centre=(160, 120), radius=20, colour=(10, 10, 173), background=(90, 90, 90)):
    img = np.full(shape + (3,), background, dtype=np.uint8)
    cv2.circle(img, centre, radius, colour, thickness=-1)
    return img


# ----------------------------------------------------------------------------------------------
# synthetic images
# ----------------------------------------------------------------------------------------------

def test_hit_finds_the_disk():
    img = disk_image(centre=(100, 140), radius=20)
    seg = segment(img, RED_PROFILE)
    assert seg is not None
    assert seg.mask.dtype == np.uint8 and seg.mask.shape == img.shape[:2]
    assert set(np.unique(seg.mask)) == {0, 255}
    assert seg.area_px == pytest.approx(np.pi * 20 ** 2, rel=0.05)
    assert seg.centroid_px == pytest.approx((100.0, 140.0), abs=0.5)
    assert seg.blobs == 1


def test_miss_returns_none():
    assert segment(disk_image(colour=(200, 60, 20)), RED_PROFILE) is None   # a blue disk
    assert segment(np.zeros((50, 60, 3), np.uint8), RED_PROFILE) is None


def test_two_blobs_keep_the_largest():
    img = disk_image(centre=(80, 120), radius=25)
    cv2.circle(img, (250, 60), 10, (10, 10, 173), thickness=-1)
    seg = segment(img, RED_PROFILE)
    assert seg.blobs == 2
    assert seg.centroid_px == pytest.approx((80.0, 120.0), abs=0.5)
    assert seg.mask[60, 250] == 0 and seg.mask[120, 80] == 255


def test_min_area():
    img = disk_image(radius=4)                       # ~50 px
    assert segment(img, RED_PROFILE) is not None
    small = LabProfile("red", RED_PROFILE.lab_min, RED_PROFILE.lab_max, 3, 5, min_area_px=200)
    assert segment(img, small) is None


def test_opening_removes_speckle():
    img = np.full((100, 100, 3), 90, np.uint8)
    img[::7, ::7] = (10, 10, 173)                    # isolated red pixels
    assert threshold_lab(img, RED_PROFILE).any()
    assert segment(img, RED_PROFILE) is None


@pytest.mark.parametrize("bad", [np.zeros((20, 20), np.uint8), np.zeros((20, 20, 4), np.uint8),
                                 np.zeros((20, 20, 3), np.float32), np.zeros((20, 20, 3), np.uint16)])
def test_bad_image_type_raises(bad):
    with pytest.raises(ValueError):
        segment(bad, RED_PROFILE)


def test_profile_from_dict_checks():
    with pytest.raises(ConfigError, match="unknown key 'lab_mid'"):
        LabProfile.from_dict("x", {"lab_min": [0, 0, 0], "lab_max": [1, 1, 1], "lab_mid": 3})
    with pytest.raises(ConfigError):
        LabProfile.from_dict("x", {"lab_min": [10, 0, 0], "lab_max": [5, 1, 1]})


# ----------------------------------------------------------------------------------------------
# the configured profiles on colour chips
# ----------------------------------------------------------------------------------------------

def chips(rgb_list, rng, sigma=3.0, size=24):
    """One row of size x size chips, one per (colour, shade), with Gaussian colour noise."""
    tiles = [np.full((size, size, 3), bgr_of(rgb, s), np.float64) for rgb in rgb_list for s in SHADES]
    img = np.concatenate(tiles, axis=1) + rng.normal(0.0, sigma, (size, size * len(tiles), 3))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def test_every_profile_is_configured():
    assert set(PROFILES) == set(TARGET_RGB)


@pytest.mark.parametrize("name", sorted(TARGET_RGB))
def test_profile_keeps_its_target_at_every_shade(name):
    img = chips([TARGET_RGB[name]], np.random.default_rng(1))
    inside = threshold_lab(img, PROFILES[name]) > 0
    assert inside.mean() > 0.99, f"{name}: only {inside.mean():.1%} of its own pixels"


@pytest.mark.parametrize("name", sorted(TARGET_RGB))
def test_profile_matches_nothing_else(name):
    others = [rgb for other, rgb in TARGET_RGB.items()
              if other != name and frozenset((name, other)) not in SHARED and rgb != TARGET_RGB[name]]
    img = chips(list(NEVER_RGB.values()) + others, np.random.default_rng(2))
    hits = threshold_lab(img, PROFILES[name]) > 0
    assert hits.sum() == 0, f"{name}: {hits.sum()} px of other colours"


# ----------------------------------------------------------------------------------------------
# segment() works on a crop: it must equal the whole-image procedure
# ----------------------------------------------------------------------------------------------

def segment_whole_image(bgr, profile):
    """The paper's procedure on the whole image, as the reference."""
    mask = threshold_lab(bgr, profile)
    def kernel(n):
        return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (n, n))
    if profile.open_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel(profile.open_px))
    if profile.close_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel(profile.close_px))
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return None
    best = int(np.argmax(stats[1:, cv2.CC_STAT_AREA])) + 1
    if stats[best, cv2.CC_STAT_AREA] < profile.min_area_px:
        return None
    blob = np.where(labels == best, np.uint8(255), np.uint8(0))
    return Segmentation(blob, int(stats[best, cv2.CC_STAT_AREA]),
                        (float(centroids[best, 0]), float(centroids[best, 1])), count - 1)


def _same(a, b):
    if a is None or b is None:
        return a is None and b is None
    return (np.array_equal(a.mask, b.mask) and a.area_px == b.area_px and a.blobs == b.blobs
            and np.allclose(a.centroid_px, b.centroid_px, atol=1e-9))


@pytest.mark.parametrize("seed", range(6))
def test_segment_equals_the_whole_image_procedure(seed):
    rng = np.random.default_rng(seed)
    img = np.full((120, 160, 3), 90, np.uint8)
    for _ in range(int(rng.integers(0, 5))):
        centre = (int(rng.integers(-5, 165)), int(rng.integers(-5, 125)))   # some touch the border
        cv2.circle(img, centre, int(rng.integers(1, 15)), (10, 10, 173), thickness=-1)
    noise = rng.normal(0.0, 12.0, img.shape)
    img = np.clip(img + noise, 0, 255).astype(np.uint8)
    for profile in (RED_PROFILE, PROFILES["bullseye"], PROFILES["mouth"]):
        assert _same(segment(img, profile), segment_whole_image(img, profile))


def test_segment_equal_areas_tie():
    img = np.full((60, 100, 3), 90, np.uint8)
    img[10:20, 10:20] = (10, 10, 173)
    img[30:40, 60:70] = (10, 10, 173)
    assert _same(segment(img, RED_PROFILE), segment_whole_image(img, RED_PROFILE))


# ----------------------------------------------------------------------------------------------
# the profiles on simulator renders (a few renders)
# ----------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sim_world():
    from hybrid_vs.kinematics import load_ur_model
    from hybrid_vs.sim.world import SimWorld

    sim_cfg = load_config("sim")
    world = SimWorld("touch", list(load_ur_model().joint_names), ["ball", "hand", "cube"],
                     sim_cfg["mount_error"], 7, 0.004, -0.75, sim_cfg["person"])
    world.set_arm(load_config("scenarios")["defaults"]["home_q"])
    yield world
    world.close()


def render_with_links(world, camera):
    """Colour image (with the simulator's colour noise) and object+link segmentation of a Kinect."""
    from hybrid_vs.sim import camera_models as cm
    from hybrid_vs.sim.simulation import camera_specs

    spec = next(s for s in camera_specs(load_config("sim")) if s.name == camera)
    intr = spec.intrinsics
    _, _, rgba, _, seg = pybullet.getCameraImage(
        intr.width, intr.height, cm.view_matrix(world.kinect_pose(camera)),
        cm.projection_matrix(intr, spec.near_m, spec.far_m), renderer=pybullet.ER_TINY_RENDERER,
        flags=pybullet.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=world.client)
    rgba = np.asarray(rgba, np.uint8).reshape(intr.height, intr.width, 4)
    bgr = cm.add_color_noise(cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGR), spec.color_noise_sigma,
                             np.random.default_rng(3))
    seg = np.asarray(seg, np.int64).reshape(intr.height, intr.width)
    body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
    link = np.where(seg >= 0, (seg >> 24) - 1, -2)
    return bgr, body, link


def test_profiles_on_simulator_renders(sim_world):
    """Ball held by the demonstrator, the gloved hand and the cube in the cell: each profile's
    blob lies on its target, and the person, table and robot match no profile."""
    def yaw_quat(yaw_rad):   # a rotation about world z, as pybullet takes it
        return (0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))

    w = sim_world
    ball = np.array([0.15, 0.0, 0.60])
    w.place("ball", ball)
    w.pose_person(ball + (0.07, 0.0, -0.01))
    w.place("hand", (0.0, 0.35, 0.45), yaw_quat(0.5))
    w.place("cube", (0.2, -0.3, 0.02), yaw_quat(0.3))
    hand, cube, ball_id = (w.props[n].body_id for n in ("hand", "cube", "ball"))
    wanted = {"ball": lambda b, link: b == ball_id, "glove": lambda b, link: b == hand,
              "palm": lambda b, link: (b == hand) & (link == 5), "cube": lambda b, link: b == cube}
    found = {name: 0 for name in wanted}
    for camera in ("kinect1", "kinect3"):
        bgr, body, link = render_with_links(w, camera)
        props = (body == ball_id) | (body == hand) | (body == cube)
        for name, profile in PROFILES.items():
            stray = (threshold_lab(bgr, profile) > 0) & ~props
            assert stray.sum() == 0, f"{name} matches {stray.sum()} px of the person/table/robot in {camera}"
            seg = segment(bgr, profile)
            if name in wanted and seg is not None:
                on_target = wanted[name](body, link)[seg.mask > 0].mean()
                assert on_target > 0.9, f"{name} in {camera}: {on_target:.0%} of its blob on the target"
                found[name] += 1
            elif name == "marker":      # not in this scene (bullseye and mouth share the ball's red)
                assert seg is None, f"marker found in {camera}"
    assert all(n > 0 for n in found.values()), found
