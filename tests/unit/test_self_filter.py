"""The wrist stereo's self-filter: the tool's pixels, and a flat target's centre without the
disparity that the block matcher spreads from the tool onto it."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.perception.self_filter import SelfFilter, ToolShape, tool_shape, wrist_self_filter
from hybrid_vs.perception.trackers import Detection, NoDetection, StereoTracker, TrackerParams
from hybrid_vs.transforms import make_transform

INTR = PinholeIntrinsics.from_fov(720, 480, math.radians(45.0))
F_PX, BASELINE_M = INTR.fx, 0.06
D_MIN, D_MAX = F_PX * BASELINE_M / 0.40, F_PX * BASELINE_M / 0.20
# the camera 5 cm beside the tool's axis and 2 cm behind the flange, looking along it
TOOL0_T_OPTICAL = make_transform(np.eye(3), (-0.05, 0.0, -0.02))
STRAW = ToolShape(length_m=0.28, radius_m=0.004)      # its tip 0.30 m in front of the camera
RED_BGR, GREY_BGR, WHITE_BGR = (10, 10, 173), (90, 90, 90), (240, 240, 240)
RED = load_profiles()["ball"]


def tip_px(z_m: float = 0.30) -> tuple[int, int]:
    return int(round(F_PX * 0.05 / z_m + INTR.cx)), int(round(INTR.cy))


def test_the_mask_covers_the_tool_widened_by_the_margin():
    bare = SelfFilter(TOOL0_T_OPTICAL, STRAW, 0).mask(INTR.width, INTR.height, F_PX, F_PX, INTR.cx, INTR.cy)
    wide = SelfFilter(TOOL0_T_OPTICAL, STRAW, 7).mask(INTR.width, INTR.height, F_PX, F_PX, INTR.cx, INTR.cy)
    u, v = tip_px()
    assert bare[v, u] and wide[v, u]
    assert not wide[v, INTR.width - 1 - u]            # the other side of the image is the target's
    assert np.all(wide[bare]) and wide.sum() > bare.sum()
    # at the tip the straw is 2 f r / z wide, and 14 px more with the margin
    width_bare = int(bare[:, u].sum())
    assert abs(width_bare - 2 * F_PX * STRAW.radius_m / 0.30) <= 2
    assert abs(int(wide[:, u].sum()) - width_bare - 14) <= 2


def test_a_tool_behind_the_camera_hides_nothing():
    flipped = make_transform(np.diag([1.0, -1.0, -1.0]), (0.0, 0.0, -0.02))   # looking back, away from it
    mask = SelfFilter(flipped, STRAW, 7).mask(INTR.width, INTR.height, F_PX, F_PX, INTR.cx, INTR.cy)
    assert not mask.any()


def flat_target_with_the_tool(fattened_px: int = 7, target_z_m: float = 0.302):
    """A red plane facing the camera at ``target_z_m`` (the mouth's 70 x 24 mm about the tip),
    the white straw in front of it up to its tip, and the straw's nearer disparity spread
    ``fattened_px`` over the red pixels beside it."""
    bgr = np.full((INTR.height, INTR.width, 3), GREY_BGR, np.uint8)
    u, v = tip_px(target_z_m)
    half_u, half_v = (int(round(F_PX * h / target_z_m)) for h in (0.035, 0.012))
    rows, cols = slice(v - half_v, v + half_v), slice(u - half_u, u + half_u)
    bgr[rows, cols] = RED_BGR
    disparity = np.zeros((INTR.height, INTR.width), np.float32)
    disparity[rows, cols] = F_PX * BASELINE_M / target_z_m
    tool = SelfFilter(TOOL0_T_OPTICAL, STRAW, 0).mask(INTR.width, INTR.height, F_PX, F_PX, INTR.cx, INTR.cy)
    spread = SelfFilter(TOOL0_T_OPTICAL, STRAW, fattened_px).mask(INTR.width, INTR.height, F_PX, F_PX,
                                                                  INTR.cx, INTR.cy)
    bgr[tool] = WHITE_BGR
    disparity[spread] = F_PX * BASELINE_M / 0.26      # the straw's body, nearer than its tip
    return bgr, disparity


def run(tracker, bgr, disparity):
    return tracker.process(bgr, disparity, F_PX, BASELINE_M, INTR.cx, INTR.cy, D_MIN, D_MAX, np.eye(4))


def test_the_filter_takes_the_tools_fattened_disparity_off_a_flat_target():
    bgr, disparity = flat_target_with_the_tool()
    params = TrackerParams(depth_window_m=0.08, self_filter=True)
    plain = run(StereoTracker(RED, TrackerParams(depth_window_m=0.08)), bgr, disparity)
    filtered = run(StereoTracker(RED, params, self_filter=SelfFilter(TOOL0_T_OPTICAL, STRAW, 7)), bgr, disparity)
    assert isinstance(plain, Detection) and isinstance(filtered, Detection)
    assert plain.position_optical[2] < 0.302 - 0.001        # pulled toward the camera
    assert abs(filtered.position_optical[2] - 0.302) < 1e-3
    assert filtered.area_px < plain.area_px


def test_the_filter_applies_only_where_the_targets_params_ask():
    self_filter = SelfFilter(TOOL0_T_OPTICAL, STRAW, 7)
    assert StereoTracker(RED, TrackerParams(), self_filter=self_filter).self_filter is None
    assert StereoTracker(RED, TrackerParams(self_filter=True), self_filter=self_filter).self_filter is self_filter
    assert StereoTracker(RED, TrackerParams(self_filter=True)).self_filter is None   # no tool given
    assert TrackerParams.from_dict({"stereo": {"self_filter": True}}).for_sensor("stereo").self_filter
    assert not TrackerParams.from_dict({"stereo": {"self_filter": True}}).for_sensor("kinect").self_filter
    with pytest.raises(ConfigError, match="self_filter"):
        TrackerParams.from_dict({"self_filter": "yes"})


def test_a_target_wholly_behind_the_tool_is_not_detected():
    bgr = np.full((INTR.height, INTR.width, 3), GREY_BGR, np.uint8)
    u, v = tip_px()
    bgr[v - 3:v + 4, u - 3:u + 4] = RED_BGR
    disparity = np.full((INTR.height, INTR.width), F_PX * BASELINE_M / 0.30, np.float32)
    tracker = StereoTracker(RED, TrackerParams(min_points=1, self_filter=True),
                            self_filter=SelfFilter(TOOL0_T_OPTICAL, STRAW, 7))
    result = run(tracker, bgr, disparity)
    assert isinstance(result, NoDetection) and result.reason == "empty_mask", result
    assert "tool" in result.detail


def test_the_tools_shapes_and_the_margin_from_the_workcell():
    workcell = load_config("workcell")
    assert tool_shape(workcell["tools"], "straw") == ToolShape(0.30, 0.004)
    assert tool_shape(workcell["tools"], "gripper") is None              # not a cylinder: not filtered
    with pytest.raises(ConfigError, match="spoon"):
        tool_shape(workcell["tools"], "spoon")
    straw = wrist_self_filter(workcell, "straw", TOOL0_T_OPTICAL)
    assert straw is not None and straw.margin_px == workcell["stereo"]["correlation_window_px"] // 2 == 7
    assert wrist_self_filter(workcell, "gripper", TOOL0_T_OPTICAL) is None
    bad = {**workcell, "stereo": {**workcell["stereo"], "correlation_window_px": 14}}
    with pytest.raises(ConfigError, match="correlation_window_px"):
        wrist_self_filter(bad, "straw", TOOL0_T_OPTICAL)
    with pytest.raises(ConfigError, match="tool0_T_optical"):
        SelfFilter(np.eye(3), STRAW, 7)
    with pytest.raises(ConfigError, match="margin_px"):
        SelfFilter(TOOL0_T_OPTICAL, STRAW, -1)
