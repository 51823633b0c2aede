"""The target predictor (constant velocity and constant acceleration)."""
import numpy as np
import pytest

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.perception.prediction import MODELS, PredictorParams, TargetFilter


def params(**kw):
    return PredictorParams.from_dict({**load_config("velocity_servo")["prediction"], **kw})


def test_it_learns_a_constant_velocity_and_predicts_past_the_latency():
    rng = np.random.default_rng(0)
    f = TargetFilter(params())
    v = np.array([0.1, -0.05, 0.02])
    predicted_err, stale_err = [], []
    for k in range(60):
        t = 0.1 * k
        f.update(t, v * t + rng.normal(0.0, 0.003, 3))
        if k >= 20:   # 0.15 s after each estimate (its latency): where the target is then
            predicted_err.append(np.linalg.norm(f.predict(t + 0.15) - v * (t + 0.15)))
            stale_err.append(np.linalg.norm(f.x[:3] - v * (t + 0.15)))
    assert np.linalg.norm(f.velocity - v) < 0.08         # 10 Hz, 3 mm of scatter: a few cm/s
    assert np.mean(stale_err) > 0.015                     # not predicting: 17 mm behind
    assert np.mean(predicted_err) < 0.75 * np.mean(stale_err)   # the velocity is noisy: 12 mm
    assert f.moving_velocity() is not None


def test_a_target_at_rest_is_at_rest_and_a_slow_one_moves():
    rng = np.random.default_rng(1)
    still, slow = TargetFilter(params()), TargetFilter(params())
    called_moving, seen_moving = 0, 0
    for k in range(100):
        t = 0.1 * k
        still.update(t, np.array([0.3, 0.0, 0.6]) + rng.normal(0.0, 0.004, 3))
        slow.update(t, np.array([0.3, 0.05 * t, 0.6]) + rng.normal(0.0, 0.004, 3))
        called_moving += still.moving_velocity() is not None
        seen_moving += slow.moving_velocity() is not None
    assert called_moving <= 5                              # 4 mm of scatter is not motion ...
    assert seen_moving >= 90                               # ... and 5 cm/s is
    f = still
    assert np.linalg.norm(f.predict(10.0) - [0.3, 0.0, 0.6]) < 0.01
    # at rest, the prediction is the mean of the rest window's estimates, not the last filtered state
    window = np.mean([r[1] for r in f._recent], axis=0)
    np.testing.assert_allclose(f.predict(10.0), window)
    assert not np.allclose(f.predict(10.0), f.x[:3])
    np.testing.assert_allclose(f.rest_position(), window)
    assert slow.rest_position() is None and TargetFilter(params()).rest_position() is None


def test_an_outlier_is_left_out_but_a_move_restarts_it():
    f = TargetFilter(params(max_rejections=2))
    for k in range(20):
        assert f.update(0.1 * k, np.zeros(3)) in ("fused", "restarted")
    jump = np.array([0.0, 0.0, 0.5])
    assert f.update(2.0, jump) == "rejected"
    assert np.linalg.norm(f.predict(2.0)) < 1e-3
    assert f.update(2.1, jump) == "rejected"
    assert f.update(2.2, jump) == "restarted"
    np.testing.assert_allclose(f.predict(2.2), jump)
    assert f.rejected == 2


@pytest.mark.parametrize("model", MODELS)
def test_gaps_and_old_stamps_restart_it_and_the_horizon_is_capped(model):
    p = params(model=model)
    f = TargetFilter(p)
    assert f.predict(0.0) is None
    f.update(0.0, np.zeros(3))
    f.update(0.1, np.array([0.01, 0.0, 0.0]))
    assert f.update(0.05, np.zeros(3)) == "restarted"          # older than the last
    assert f.update(0.05 + p.reset_after_s + 0.1, np.ones(3)) == "restarted"
    f2 = TargetFilter(p)
    for k in range(30):
        f2.update(0.1 * k, np.array([0.1 * 0.1 * k, 0.0, 0.0]))
    far = f2.predict(2.9 + 10.0)
    capped = f2.predict(2.9 + p.max_horizon_s)
    np.testing.assert_allclose(far, capped)


def test_bad_input_and_bad_config_are_refused():
    f = TargetFilter(params())
    with pytest.raises(ValueError, match="3 finite"):
        f.update(0.0, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ConfigError, match="max_rejections"):
        params(max_rejections=2.5)
    with pytest.raises(ConfigError, match="accel_std_mps2"):
        params(accel_std_mps2=0.0)
    with pytest.raises(ConfigError, match="model.*constant_velocity, constant_acceleration"):
        params(model="constant_jerk")
    with pytest.raises(ConfigError, match="jerk_std_mps3"):
        params(jerk_std_mps3=-1.0)


def _round_a_circle(model: str, seed: int = 3) -> tuple[float, float]:
    """The follow circle's motion (radius 0.15 m at 0.15 m/s, in the plane x = 0.25 m), seen at 10 Hz
    with 2 mm of scatter per axis and used 0.15-0.25 s after each capture: the mean outward
    (radial) error of the predicted position (m) and velocity (m/s)."""
    rng = np.random.default_rng(seed)
    f = TargetFilter(params(model=model))
    centre, radius, omega = np.array([0.25, 0.0, 0.6]), 0.15, 1.0

    def at(t):   # the position (m) and the outward unit vector
        outward = np.array([0.0, np.cos(omega * t), np.sin(omega * t)])
        return centre + radius * outward, outward
    radial_p, radial_v = [], []
    for k in range(200):
        t = 0.1 * k
        f.update(t, at(t)[0] + rng.normal(0.0, 0.002, 3))
        if k < 30:
            continue
        for lead in (0.15, 0.2, 0.25):
            truth, outward = at(t + lead)
            truth_v = radius * omega * np.array([0.0, -outward[2], outward[1]])
            p, v = f.predict(t + lead), f.moving_velocity(t + lead)
            radial_p.append(float((p - truth) @ outward))
            radial_v.append(float((v - truth_v) @ outward))
    return float(np.mean(radial_p)), float(np.mean(radial_v))


def test_round_a_bend_the_constant_acceleration_model_keeps_on_the_path():
    cv_p, cv_v = _round_a_circle("constant_velocity")
    ca_p, ca_v = _round_a_circle("constant_acceleration")
    # a constant velocity runs outward of the bend: by a*h in velocity (0.15 m/s^2 x ~0.2 s) and
    # by more than a*h^2/2 in position (its velocity lags as well); the scatter is another matter
    # (white here, which the acceleration's own noise adds to: no smaller RMS is asserted)
    assert cv_v > 0.02 and cv_p > 0.002
    assert abs(ca_v) < cv_v / 3.0 and abs(ca_p) < cv_p / 3.0


def test_the_constant_acceleration_model_learns_an_acceleration():
    rng = np.random.default_rng(4)
    f, cv = TargetFilter(params(model="constant_acceleration")), TargetFilter(params(model="constant_velocity"))
    a = np.array([0.0, 0.2, -0.1])
    learnt, ca_err, cv_err = [], [], []
    for k in range(80):
        t = 0.1 * k
        z = 0.5 * a * t * t + rng.normal(0.0, 0.002, 3)
        f.update(t, z)
        cv.update(t, z)
        if k >= 40:
            learnt.append(f.x[6:9].copy())
            truth = 0.5 * a * (t + 0.2) ** 2
            along = a / np.linalg.norm(a)   # the signed error along the acceleration: the bias
            ca_err.append(float((f.predict(t + 0.2) - truth) @ along))
            cv_err.append(float((cv.predict(t + 0.2) - truth) @ along))
    # a white jerk of 1 m/s^3 keeps the acceleration loose (0.1-0.2 m/s^2 of scatter frame to frame)
    assert np.linalg.norm(np.mean(learnt, axis=0) - a) < 0.05
    np.testing.assert_allclose(f.moving_velocity(t + 0.2), f.velocity + 0.2 * f.x[6:9])
    np.testing.assert_allclose(cv.moving_velocity(t + 0.2), cv.velocity)
    assert np.mean(cv_err) < -0.002 and abs(np.mean(ca_err)) < abs(np.mean(cv_err)) / 3.0
