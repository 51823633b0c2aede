"""The Master's switching rules as a pure state machine."""
import numpy as np
import pytest

from hybrid_vs.config import ConfigError
from hybrid_vs.master import EINH, ETOH, MasterParams, MasterStateMachine, Sighting

P = np.zeros(3)


def test_starts_in_etoh_and_switches_past_the_margin():
    m = MasterStateMachine()
    assert m.decide(0.0).mode == ETOH
    m.etoh(Sighting(0.0, P))
    m.einh(Sighting(0.1, P, frustum_distance_m=0.03))  # inside, but within the 5 cm margin
    assert m.decide(0.1).mode == ETOH
    m.einh(Sighting(0.2, P, frustum_distance_m=0.06))
    d = m.decide(0.2)
    assert d.mode == EINH and d.switched and d.target.frustum_distance_m == pytest.approx(0.06)


def test_crossing_the_boundary_within_the_margin_does_not_oscillate():
    m = MasterStateMachine()
    m.etoh(Sighting(0.0, P))
    modes = []
    t = 0.0
    for distance in [0.01, -0.01, 0.02, -0.02, 0.04, -0.005, 0.045, 0.0]:
        t += 0.1
        m.einh(Sighting(t, P, frustum_distance_m=distance))
        modes.append(m.decide(t).mode)
    assert modes == [ETOH] * len(modes)
    assert m.switches == 0


def test_inside_without_a_break_for_the_dwell_switches_within_the_margin():
    m = MasterStateMachine(MasterParams(inside_dwell_s=1.0))
    m.etoh(Sighting(0.0, P))
    modes, t = [], 0.0
    for k in range(8):                          # inside by 3 cm, then a break (outside) at 0.7 s
        t = 0.1 * k
        m.einh(Sighting(t, P, frustum_distance_m=-0.01 if k == 7 else 0.03))
        modes.append(m.decide(t).mode)
    assert modes == [ETOH] * 8
    for k in range(8, 30):                      # the clock starts again at 0.8 s
        t = 0.1 * k
        m.einh(Sighting(t, P, frustum_distance_m=0.03))
        d = m.decide(t)
        if d.mode == EINH:
            break
    assert d.mode == EINH and t == pytest.approx(1.8) and "for 1.0 s" in d.reason
    # a stereo detection gone stale is a break too
    m2 = MasterStateMachine(MasterParams(inside_dwell_s=1.0, einh_max_age_s=0.3))
    m2.einh(Sighting(0.0, P, frustum_distance_m=0.03))
    assert m2.decide(0.0).mode == ETOH
    assert m2.decide(0.5).mode == ETOH          # 0.5 s old: lost
    m2.einh(Sighting(0.6, P, frustum_distance_m=0.03))
    assert m2.decide(1.2).mode == ETOH          # inside since 0.6 s only
    assert m2.decide(1.6).mode == ETOH          # stale again (1.0 s old)
    # and the shipped Master uses it
    from hybrid_vs.config import load_config
    assert MasterParams.from_dict(load_config("master")["switching"]).inside_dwell_s > 0.0


def test_in_einh_it_stays_inside_and_leaves_at_once_when_outside():
    m = MasterStateMachine()
    m.einh(Sighting(0.0, P, frustum_distance_m=0.07))
    assert m.decide(0.0).mode == EINH
    m.einh(Sighting(0.1, P, frustum_distance_m=0.001))  # no hysteresis back, but still inside
    assert m.decide(0.1).mode == EINH
    m.einh(Sighting(0.2, P, frustum_distance_m=-0.001))
    d = m.decide(0.2)
    assert d.mode == ETOH and d.switched and "left" in d.reason


def test_a_loss_switches_back_at_once():
    m = MasterStateMachine(MasterParams(einh_max_age_s=0.3))
    m.etoh(Sighting(0.0, P))
    m.einh(Sighting(0.0, P, frustum_distance_m=0.07))
    assert m.decide(0.05).mode == EINH
    m.etoh(Sighting(0.3, P + 1.0))
    d = m.decide(0.31)  # the last stereo detection is 0.31 s old: occluded
    assert d.mode == ETOH and "lost" in d.reason
    np.testing.assert_allclose(d.target.position_world, P + 1.0)


def test_kinect_only_never_switches():
    m = MasterStateMachine(MasterParams(mode="kinect_only"))
    m.einh(Sighting(0.0, P, frustum_distance_m=0.08))
    assert m.decide(0.0).mode == ETOH


def test_no_target_for_longer_than_the_timeout_is_reported():
    m = MasterStateMachine(MasterParams(no_target_timeout_s=2.0))
    assert not m.decide(0.0).target_lost      # the timeout runs from the start
    assert m.decide(2.1).target_lost           # and nothing came
    m.etoh(Sighting(1.0, P))
    assert not m.decide(2.5).target_lost
    d = m.decide(3.1)
    assert d.target_lost and d.target is None


def test_params_are_checked():
    with pytest.raises(ConfigError, match="bogus"):
        MasterParams.from_dict({"bogus": 1})
    with pytest.raises(ConfigError, match="mode"):
        MasterParams.from_dict({"mode": "einh_only"})
    assert MasterParams.from_dict({"hysteresis_m": 0.04}).hysteresis_m == 0.04


def test_camera_selection_leaves_out_stale_and_disagreeing_kinects():
    from hybrid_vs.master import select_etoh_cameras
    cams = ("kinect1", "kinect2", "kinect3", "kinect4")
    p = MasterParams(camera_agree_m=0.05)
    here = np.array([0.1, 0.0, 0.5])
    latest = {"kinect1": Sighting(9.9, here), "kinect2": Sighting(9.9, here + 0.01),
              "kinect3": Sighting(9.9, here + np.array([0.3, 0.0, 0.0])),  # disagrees
              "kinect4": Sighting(5.0, here)}                               # stale
    assert select_etoh_cameras(latest, 10.0, p, cams) == ("kinect1", "kinect2")
    # Fewer than two good ones: all, and fusion falls back on what it has.
    assert select_etoh_cameras({"kinect1": Sighting(9.9, here)}, 10.0, p, cams) == cams
