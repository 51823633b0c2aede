"""The scripted demonstrator: waypoints, pauses, speed."""
import numpy as np
import pytest

from hybrid_vs.sim.demonstrator import Demonstrator, demonstrator_from_config, min_jerk


def test_pauses_then_moves_at_the_mean_speed():
    demo = Demonstrator(np.array([[0.0, 0.0, 0.5], [0.3, 0.0, 0.5]]), speed_mps=0.1, pause_s=2.0)
    np.testing.assert_allclose(demo.position(1.9), [0.0, 0.0, 0.5])       # pausing at the first
    np.testing.assert_allclose(demo.position(2.0 + 1.5), [0.15, 0.0, 0.5])  # halfway after half the 3 s leg
    np.testing.assert_allclose(demo.position(10.0), [0.3, 0.0, 0.5])      # stays at the last
    assert demo.waypoint_index(1.0) == 0
    assert demo.waypoint_index(3.0) == 1


def test_motion_is_smooth_and_bounded_by_twice_the_mean_speed():
    demo = Demonstrator(np.array([[0.0, 0.0, 0.5], [0.4, 0.2, 0.7], [-0.2, 0.1, 0.4]]), 0.15, 1.0)
    t = np.arange(0.0, demo.cycle_s, 0.01)
    pos = np.array([demo.position(ti) for ti in t])
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / 0.01
    assert speed.max() <= 1.875 * 0.15 + 1e-6  # minimum jerk peaks at 15/8 of the mean
    assert np.all(np.isfinite(pos))


def test_loop_returns_to_the_start():
    demo = Demonstrator(np.array([[0.0, 0.0, 0.5], [0.2, 0.0, 0.5]]), 0.1, 0.5, loop=True)
    np.testing.assert_allclose(demo.position(demo.cycle_s + 0.1), demo.position(0.1))


@pytest.mark.parametrize("waypoints, speed, pause", [
    ([[0.0, 0.0]], 0.1, 1.0), ([[0.0, float("nan"), 0.0]], 0.1, 1.0), ([[0, 0, 0]], 0.0, 1.0),
    ([[0, 0, 0]], 0.1, -1.0)])
def test_bad_specs_are_refused(waypoints, speed, pause):
    with pytest.raises(ValueError):
        Demonstrator(np.array(waypoints, dtype=float), speed, pause)


def test_min_jerk_profile():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)


def test_from_config_and_waypoint_override():
    spec = {"waypoints": [[0, 0, 0.5], [0.1, 0, 0.5]], "speed": 0.1, "pause": 1.0}
    demo = demonstrator_from_config(spec, waypoints=[[0.2, 0.2, 0.6]])
    np.testing.assert_allclose(demo.position(5.0), [0.2, 0.2, 0.6])


def test_the_gated_demonstrator_waits_for_its_release():
    from hybrid_vs.sim.demonstrator import GatedDemonstrator
    demo = GatedDemonstrator(np.array([[0.0, 0.0, 0.5], [0.3, 0.0, 0.5]]), speed_mps=0.15)
    assert np.allclose(demo.position(100.0), [0.0, 0.0, 0.5]) and demo.arrived(100.0)
    assert demo.release(100.0)
    assert demo.waypoint_index(100.0) == 1 and not demo.arrived(101.0)
    assert demo.arrival_time() == pytest.approx(102.0)
    mid = demo.position(101.0)
    assert 0.0 < mid[0] < 0.3
    assert np.allclose(demo.position(102.0), [0.3, 0.0, 0.5]) and demo.arrived(102.0)
    assert not demo.release(103.0)  # the last waypoint
    looping = GatedDemonstrator(demo.waypoints, speed_mps=0.15, loop=True)
    assert looping.release(0.0) and looping.release(5.0) and looping.waypoint_index(5.0) == 0
    # a leg starts where the target really is (a ball pushed aside), and ends at the waypoint
    off = GatedDemonstrator(demo.waypoints, speed_mps=0.15)
    assert off.release(10.0, from_offset=np.array([0.0, 0.01, 0.0]))
    np.testing.assert_allclose(off.position(10.0), [0.0, 0.01, 0.5])
    np.testing.assert_allclose(off.position(12.1), [0.3, 0.0, 0.5])


def test_pause_windows_are_where_the_target_rests():
    pts = np.array([[0.0, 0.0, 0.5], [0.3, 0.0, 0.5], [0.3, 0.4, 0.5]])
    demo = Demonstrator(pts, speed_mps=0.1, pause_s=2.0, loop=True)
    for visit in range(7):
        start, end = demo.pause_window(visit)
        assert end - start == pytest.approx(2.0)
        for t in np.linspace(start, end, 5):
            np.testing.assert_allclose(demo.position(t), pts[visit % 3], atol=1e-12)
        assert not np.allclose(demo.position(end + 0.5), pts[visit % 3])   # it moves on after
    assert demo.pause_window(3)[0] == pytest.approx(demo.cycle_s)
    once = Demonstrator(pts, speed_mps=0.1, pause_s=2.0)
    with pytest.raises(IndexError):
        once.pause_window(3)
