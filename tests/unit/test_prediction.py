"""The constant-velocity target predictor."""
import numpy as np
import pytest

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.perception.prediction import ConstantVelocityFilter, PredictorParams


def params(**kw):
    return PredictorParams.from_dict({**load_config("velocity_servo")["prediction"], **kw})


def test_it_learns_a_constant_velocity_and_predicts_past_the_latency():
    rng = np.random.default_rng(0)
    f = ConstantVelocityFilter(params())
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
    still, slow = ConstantVelocityFilter(params()), ConstantVelocityFilter(params())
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
    assert slow.rest_position() is None and ConstantVelocityFilter(params()).rest_position() is None


def test_an_outlier_is_left_out_but_a_move_restarts_it():
    f = ConstantVelocityFilter(params(max_rejections=2))
    for k in range(20):
        assert f.update(0.1 * k, np.zeros(3)) in ("fused", "restarted")
    jump = np.array([0.0, 0.0, 0.5])
    assert f.update(2.0, jump) == "rejected"
    assert np.linalg.norm(f.predict(2.0)) < 1e-3
    assert f.update(2.1, jump) == "rejected"
    assert f.update(2.2, jump) == "restarted"
    np.testing.assert_allclose(f.predict(2.2), jump)
    assert f.rejected == 2


def test_gaps_and_old_stamps_restart_it_and_the_horizon_is_capped():
    p = params()
    f = ConstantVelocityFilter(p)
    assert f.predict(0.0) is None
    f.update(0.0, np.zeros(3))
    f.update(0.1, np.array([0.01, 0.0, 0.0]))
    assert f.update(0.05, np.zeros(3)) == "restarted"          # older than the last
    assert f.update(0.05 + p.reset_after_s + 0.1, np.ones(3)) == "restarted"
    f2 = ConstantVelocityFilter(p)
    for k in range(30):
        f2.update(0.1 * k, np.array([0.1 * 0.1 * k, 0.0, 0.0]))
    far = f2.predict(2.9 + 10.0)
    capped = f2.predict(2.9 + p.max_horizon_s)
    np.testing.assert_allclose(far, capped)


def test_bad_input_and_bad_config_are_refused():
    f = ConstantVelocityFilter(params())
    with pytest.raises(ValueError, match="3 finite"):
        f.update(0.0, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ConfigError, match="max_rejections"):
        params(max_rejections=2.5)
    with pytest.raises(ConfigError, match="accel_std_mps2"):
        params(accel_std_mps2=0.0)
