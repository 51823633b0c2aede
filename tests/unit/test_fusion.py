"""Tests of hybrid_vs.perception.fusion: the paper's EtoH rule (two closest cameras that see the
target, else all available), staleness, the allowed subset and NaN reports."""
from __future__ import annotations

import numpy as np
import pytest

from hybrid_vs.perception.fusion import RULE_ALL_AVAILABLE, RULE_CLOSEST_TWO, EtohFusion

# Kinects at the table corners, as in config/workcell.yaml
CAMERAS = {
    "kinect1": (1.1, 1.1, 1.3),
    "kinect2": (-1.1, 1.1, 1.3),
    "kinect3": (-1.1, -1.1, 1.3),
    "kinect4": (1.1, -1.1, 1.3),
}
TARGET = np.array([0.6, 0.5, 0.6])     # nearest kinect1, then kinect4 / kinect2
MAX_AGE_S = 0.5


def report_all(fusion, stamp=10.0, offsets=None):
    """Each camera reports the target plus its own offset (m), so that the averages differ."""
    offsets = offsets or {"kinect1": (0.01, 0, 0), "kinect2": (0, 0.02, 0), "kinect3": (0, 0, 0.04),
                          "kinect4": (-0.03, 0, 0)}
    for cam, off in offsets.items():
        assert fusion.update(cam, stamp, TARGET + np.asarray(off))
    return {cam: TARGET + np.asarray(off) for cam, off in offsets.items()}


def test_picks_the_two_closest_cameras():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    reports = report_all(fusion)
    out = fusion.fuse(10.1)
    assert out.rule == RULE_CLOSEST_TWO
    # provisional = mean of the four reports; closest: kinect1 (d~0.96) then kinect4 (~1.80) vs
    # kinect2 (~1.96)
    assert out.cameras_used == ["kinect1", "kinect4"]
    np.testing.assert_allclose(out.position_world, (reports["kinect1"] + reports["kinect4"]) / 2)
    assert out.stamp_s == 10.0


def test_distance_is_to_the_provisional_estimate_not_each_report():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    # kinect3 reports a wildly wrong point right next to itself; the provisional mean of all
    # three is still nearest kinect1/kinect4's side, so kinect3 is not among the two closest.
    fusion.update("kinect1", 1.0, TARGET)
    fusion.update("kinect4", 1.0, TARGET + (0.02, 0, 0))
    fusion.update("kinect3", 1.0, (-1.0, -1.0, 1.2))
    out = fusion.fuse(1.0)
    assert out.cameras_used == ["kinect1", "kinect4"]


def test_falls_back_to_all_available():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    fusion.update("kinect3", 5.0, TARGET)
    out = fusion.fuse(5.2)
    assert out.rule == RULE_ALL_AVAILABLE and out.cameras_used == ["kinect3"]
    np.testing.assert_allclose(out.position_world, TARGET)
    assert EtohFusion(CAMERAS, MAX_AGE_S).fuse(5.0) is None


def test_fov_check_limits_who_sees_it():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    report_all(fusion)
    first = fusion.fuse(10.0)
    assert first.rule == RULE_CLOSEST_TWO
    calls = []

    def only_kinect2(camera, point_world):
        calls.append((camera, tuple(point_world)))
        return camera == "kinect2"

    reports = report_all(fusion, stamp=10.2)
    out = fusion.fuse(10.2, fov_check=only_kinect2)
    # one camera sees the previous estimate: fall back to all fresh detections
    assert out.rule == RULE_ALL_AVAILABLE
    assert out.cameras_used == sorted(CAMERAS)
    np.testing.assert_allclose(out.position_world, np.mean(list(reports.values()), axis=0))
    assert {c for c, _ in calls} == set(CAMERAS)
    np.testing.assert_allclose(calls[0][1], first.position_world)
    # two see it: the closest two of those
    out = fusion.fuse(10.2, fov_check=lambda cam, p: cam in ("kinect2", "kinect3"))
    assert out.rule == RULE_CLOSEST_TWO and out.cameras_used == ["kinect2", "kinect3"]


def test_drops_stale_detections():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    fusion.update("kinect1", 1.0, TARGET)
    fusion.update("kinect4", 1.3, TARGET + (0.02, 0, 0))
    fusion.update("kinect2", 1.4, TARGET + (0, 0.02, 0))
    out = fusion.fuse(1.4)
    assert out.cameras_used == ["kinect1", "kinect4"]            # all fresh (age <= 0.5 s)
    out = fusion.fuse(1.6)                                        # kinect1 is 0.6 s old
    assert out.cameras_used == ["kinect2", "kinect4"] and out.stamp_s == 1.4
    out = fusion.fuse(1.85)                                       # only kinect2 is fresh
    assert out.rule == RULE_ALL_AVAILABLE and out.cameras_used == ["kinect2"]
    assert fusion.fuse(3.0) is None


def test_allowed_subset_is_respected():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    reports = report_all(fusion)
    out = fusion.fuse(10.0, allowed={"kinect2", "kinect3"})
    assert out.rule == RULE_CLOSEST_TWO and out.cameras_used == ["kinect2", "kinect3"]
    out = fusion.fuse(10.0, allowed={"kinect3"})
    assert out.rule == RULE_ALL_AVAILABLE and out.cameras_used == ["kinect3"]
    np.testing.assert_allclose(out.position_world, reports["kinect3"])
    assert fusion.fuse(10.0, allowed=set()) is None
    with pytest.raises(ValueError, match="kinect9"):
        fusion.fuse(10.0, allowed={"kinect9"})


def test_nan_reports_are_ignored():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    assert fusion.update("kinect1", 1.0, TARGET)
    assert not fusion.update("kinect1", 1.2, (np.nan, 0.0, 0.0))   # the earlier one stays
    assert not fusion.update("kinect4", 1.2, (0.0, np.inf, 0.0))
    assert not fusion.update("kinect2", np.nan, TARGET)
    out = fusion.fuse(1.2)
    assert out.cameras_used == ["kinect1"] and out.stamp_s == 1.0
    assert np.all(np.isfinite(out.position_world))


def test_clear_reset_and_bad_input():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    report_all(fusion)
    fusion.clear("kinect1")
    assert "kinect1" not in fusion.fuse(10.0).cameras_used
    fusion.reset()
    assert fusion.fuse(10.0) is None and fusion.previous is None
    with pytest.raises(ValueError):
        fusion.update("kinect7", 1.0, TARGET)
    with pytest.raises(ValueError):
        fusion.update("kinect1", 1.0, (1.0, 2.0))
    with pytest.raises(ValueError):
        EtohFusion({}, 0.5)
    with pytest.raises(ValueError):
        EtohFusion({"k": (np.nan, 0, 0)}, 0.5)
    with pytest.raises(ValueError):
        EtohFusion(CAMERAS, -1.0)
    np.testing.assert_allclose(fusion.camera_positions["kinect2"], CAMERAS["kinect2"])


def test_fuse_new_gives_an_estimate_only_when_a_newer_detection_went_into_it():
    fusion = EtohFusion(CAMERAS, MAX_AGE_S)
    assert fusion.fuse_new(10.0) is None                     # nothing seen yet
    report_all(fusion, stamp=10.0)
    first = fusion.fuse_new(10.05)
    assert first is not None and first.cameras_used == ["kinect1", "kinect4"]
    assert fusion.fuse_new(10.06) is None                    # the same detections again: no copy
    fusion.update("kinect3", 10.1, TARGET)                   # newer, but not one of the two closest
    assert fusion.fuse(10.12).stamp_s == 10.0 and fusion.fuse_new(10.12) is None
    fusion.update("kinect4", 10.2, TARGET)                   # one of the two: a new estimate
    assert fusion.fuse_new(10.22).stamp_s == pytest.approx(10.2)
    fusion.reset()
    report_all(fusion, stamp=9.0)                            # after a reset, older stamps count again
    assert fusion.fuse_new(9.1) is not None
