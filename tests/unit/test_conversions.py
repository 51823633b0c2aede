"""Message conversions: round trips and refusals of malformed messages."""
import math

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, Pose
from sensor_msgs.msg import Image
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hybrid_vs.kinematics import load_ur_model
from hybrid_vs.ros import conversions as conv
from hybrid_vs.transforms import make_transform, rpy_to_matrix

NAMES = list(load_ur_model().joint_names)


@pytest.mark.parametrize("encoding, array", [
    ("bgr8", np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)),
    ("16UC1", np.random.default_rng(1).integers(0, 65535, (4, 5), dtype=np.uint16)),
    ("32FC1", np.random.default_rng(2).random((4, 5), dtype=np.float32)),
])
def test_image_round_trip(encoding, array):
    msg = conv.image_msg(array, encoding, 1.5, "cam")
    assert msg.header.stamp.to_sec() == pytest.approx(1.5) and msg.header.frame_id == "cam"
    np.testing.assert_array_equal(conv.image_from_msg(msg), array)


def test_image_with_padded_rows():
    array = np.arange(12, dtype=np.uint8).reshape(3, 4)
    msg = Image(height=3, width=4, encoding="mono8", step=6, data=bytes(np.pad(array, ((0, 0), (0, 2))).tobytes()))
    np.testing.assert_array_equal(conv.image_from_msg(msg), array)


@pytest.mark.parametrize("msg, match", [
    (Image(height=2, width=2, encoding="yuv422", step=4, data=b"\0" * 8), "not supported"),
    (Image(height=2, width=2, encoding="16UC1", step=4, data=b"\0" * 6), "bytes"),
    (Image(height=0, width=2, encoding="mono8", step=2, data=b""), "empty"),
])
def test_malformed_images_are_refused(msg, match):
    with pytest.raises(conv.MessageError, match=match):
        conv.image_from_msg(msg)


def test_wrong_encoding_is_refused():
    msg = conv.image_msg(np.zeros((2, 2), np.uint16), "16UC1", 0.0, "cam")
    with pytest.raises(conv.MessageError, match="expected"):
        conv.image_from_msg(msg, ["bgr8"])


def test_pose_round_trip():
    world_T_x = make_transform(rpy_to_matrix((0.3, -0.2, 1.1)), (0.1, -0.2, 0.3))
    back = conv.matrix_from_pose(conv.pose_stamped_msg(world_T_x, 2.0, "world").pose)
    np.testing.assert_allclose(back, world_T_x, atol=1e-12)


def test_non_finite_pose_and_point_are_refused():
    pose = Pose()
    pose.orientation.w = 1.0
    pose.position.x = math.nan
    with pytest.raises(conv.MessageError):
        conv.matrix_from_pose(pose)
    pose.position.x = 0.0
    pose.orientation.w = 0.0
    with pytest.raises(conv.MessageError):
        conv.matrix_from_pose(pose)
    point = conv.point_stamped_msg([0.0, math.inf, 0.0], 0.0, "world")
    with pytest.raises(conv.MessageError, match="non-finite"):
        conv.point_from_msg(point)
    with pytest.raises(conv.MessageError, match="frame"):
        conv.point_from_msg(PointStamped(), expect_frame="world")


def test_trajectory_from_msg_reorders_and_keeps_the_start_stamp():
    msg = JointTrajectory(joint_names=NAMES[::-1])
    msg.header.stamp = conv.to_time(4.0)
    msg.points.append(JointTrajectoryPoint(positions=list(range(6)), time_from_start=conv.duration(1.0)))
    traj = conv.trajectory_from_msg(msg, NAMES)
    np.testing.assert_allclose(traj.positions[0], list(range(6))[::-1])
    assert traj.start_time == pytest.approx(4.0)


def test_trajectory_without_points_is_refused():
    with pytest.raises(conv.MessageError, match="no points"):
        conv.trajectory_from_msg(JointTrajectory(joint_names=NAMES), NAMES)


def test_transform_round_trip():
    a_T_b = make_transform(rpy_to_matrix((0.1, 0.2, 0.3)), (1.0, 2.0, 3.0))
    msg = conv.transform_stamped_msg(a_T_b, "a", "b", 0.0)
    assert (msg.header.frame_id, msg.child_frame_id) == ("a", "b")
    np.testing.assert_allclose(conv.matrix_from_transform(msg), a_T_b, atol=1e-12)


def test_camera_info_intrinsics():
    k = np.array([[365.0, 0, 255.5], [0, 365.0, 211.5], [0, 0, 1]])
    info = conv.camera_info_msg(512, 424, k, 0.0, "kinect1_ir_optical_frame")
    assert conv.intrinsics_from_camera_info(info) == (512, 424, 365.0, 365.0, 255.5, 211.5)
    info.K = [0.0] * 9
    with pytest.raises(conv.MessageError):
        conv.intrinsics_from_camera_info(info)


def test_joint_trajectory_round_trip_keeps_every_field():
    from hybrid_vs.arm.trajectory import Trajectory
    names = ["a", "b", "c", "d", "e", "f"]
    rng = np.random.default_rng(2)
    traj = Trajectory(np.array([0.0, 0.1, 0.25]), rng.normal(size=(3, 6)), rng.normal(size=(3, 6)),
                      rng.normal(size=(3, 6)))
    msg = conv.joint_trajectory_msg(traj, names)
    back = conv.trajectory_from_msg(msg, names)
    assert np.allclose(back.times, traj.times) and np.allclose(back.positions, traj.positions)
    assert np.allclose(back.velocities, traj.velocities) and np.allclose(back.accelerations, traj.accelerations)
    assert back.start_time == 0.0


def test_joint_positions_are_reordered_and_checked():
    from sensor_msgs.msg import JointState
    msg = JointState(name=["b", "a"], position=[2.0, 1.0])
    assert conv.joint_positions_from_msg(msg, ["a", "b"]).tolist() == [1.0, 2.0]
    for bad in (JointState(name=["a"], position=[1.0]), JointState(name=["a", "b"], position=[1.0]),
                JointState(name=["a", "b"], position=[1.0, float("nan")])):
        with pytest.raises(conv.MessageError):
            conv.joint_positions_from_msg(bad, ["a", "b"])


def test_points_beyond_any_sensor_range_are_refused():
    far = conv.point_stamped_msg([0.0, 0.0, conv.MAX_POINT_RANGE_M + 1.0], 1.0, "world")
    with pytest.raises(conv.MessageError, match="beyond"):
        conv.point_from_msg(far, expect_frame="world")
    near = conv.point_stamped_msg([0.3, -0.2, 0.5], 1.0, "world")
    assert conv.point_from_msg(near, expect_frame="world").tolist() == [0.3, -0.2, 0.5]


def test_joint_states_beyond_the_limits_are_refused_only_when_limits_are_given():
    names = ["a", "b"]
    msg = conv.joint_state_msg(1.0, names, [0.1, 7.0], [0.0, 0.0])
    assert conv.joint_positions_from_msg(msg, names).tolist() == [0.1, 7.0]
    with pytest.raises(conv.MessageError, match=r"\['b'\] beyond the joint limits"):
        conv.joint_positions_from_msg(msg, names, [-6.28, -6.28], [6.28, 6.28])
    inside = conv.joint_state_msg(1.0, names, [0.1, 6.30], [0.0, 0.0])  # within the margin
    assert conv.joint_positions_from_msg(inside, names, [-6.28, -6.28], [6.28, 6.28])[1] == pytest.approx(6.30)


def test_frame_and_disparity_checks():
    msg = conv.disparity_msg(np.zeros((4, 5), np.float32), 500.0, 0.06, 1.0, 64.0, 0.1, 1.0, "stereo_optical_frame")
    conv.check_frame(msg.header, "stereo_optical_frame", "disparity")
    conv.check_disparity(msg)
    with pytest.raises(conv.MessageError, match="in frame 'tool0', expected 'stereo_optical_frame'"):
        conv.check_frame(conv.header(1.0, "tool0"), "stereo_optical_frame", "disparity")
    msg.f = float("nan")
    with pytest.raises(conv.MessageError, match="f=nan"):
        conv.check_disparity(msg)


def test_stamps_far_in_the_future_are_refused():
    ahead = conv.point_stamped_msg([0.3, 0.0, 0.5], 100.0 + conv.MAX_STAMP_AHEAD_S + 1.0, "world")
    with pytest.raises(conv.MessageError, match="in the future"):
        conv.point_from_msg(ahead, expect_frame="world", now_s=100.0)
    conv.point_from_msg(ahead, expect_frame="world")  # no clock given: no stamp check
    late = conv.joint_state_msg(500.0, ["a"], [0.0], [0.0])
    with pytest.raises(conv.MessageError, match="joint state stamped"):
        conv.joint_positions_from_msg(late, ["a"], now_s=10.0)


def test_joint_states_naming_a_joint_twice_or_with_bad_velocities_are_refused():
    twice = conv.joint_state_msg(1.0, ["a", "a"], [0.1, 0.2], [0.0, 0.0])
    with pytest.raises(conv.MessageError, match="twice"):
        conv.joint_positions_from_msg(twice, ["a"])
    nan_velocity = conv.joint_state_msg(1.0, ["a", "b"], [0.1, 0.2], [0.0, math.nan])
    with pytest.raises(conv.MessageError, match="velocities"):
        conv.joint_positions_from_msg(nan_velocity, ["a", "b"])


def test_a_kinect2_bridge_camera_info_with_a_non_zero_d_gives_its_k():
    """kinect2_bridge's sd camera_info carries the factory D although the images are rectified:
    the intrinsics are K's, D is never applied again."""
    from hybrid_vs.config import load_config
    k = np.array([[365.0, 0, 255.5], [0, 365.0, 211.5], [0, 0, 1]])
    d = load_config("sim")["kinect"]["camera_info_d"]
    assert any(d)
    info = conv.camera_info_msg(512, 424, k, 0.0, "kinect1_ir_optical_frame", d=d)
    assert list(info.D) == d and info.distortion_model == "plumb_bob"
    assert conv.intrinsics_from_camera_info(info) == (512, 424, 365.0, 365.0, 255.5, 211.5)
    assert conv.check_camera_info(info, "kinect1_ir_optical_frame")[:2] == (512, 424)


def test_old_calibration_files_name_the_kinect_frame_rgb_and_are_read_as_ir(tmp_path):
    from hybrid_vs.calibration.io import kinect_frame_links, load_calibration, shipped_calibration_file
    text = shipped_calibration_file(None).read_text().replace("_ir_optical_frame", "_rgb_optical_frame")
    (tmp_path / "old.yaml").write_text(text)
    old, new = load_calibration(tmp_path / "old.yaml"), load_calibration(shipped_calibration_file(None))
    for k in ("kinect1", "kinect4"):
        np.testing.assert_allclose(old.frame(f"{k}_ir_optical_frame").parent_T_child,
                                   new.frame(f"{k}_ir_optical_frame").parent_T_child)
    links = {f.child: f for f in kinect_frame_links(new)}
    assert links["kinect2_rgb_optical_frame"].parent == "kinect2_ir_optical_frame"
    np.testing.assert_allclose(links["kinect2_rgb_optical_frame"].parent_T_child, np.eye(4))


def test_camera_info_needs_its_principal_point_inside_the_image():
    k = np.array([[365.0, 0.0, 256.0], [0.0, 365.0, 212.0], [0.0, 0.0, 1.0]])
    assert conv.intrinsics_from_camera_info(conv.camera_info_msg(512, 424, k, 1.0, "cam"))[:2] == (512, 424)
    with pytest.raises(conv.MessageError, match="no valid intrinsics"):
        conv.intrinsics_from_camera_info(conv.camera_info_msg(128, 100, k, 1.0, "cam"))  # cx beyond the width


def test_disparity_in_stereo_image_procs_dialect_is_taken():
    """stereo_image_proc's defaults: min_disparity 0, invalid pixels -1 (below it), not NaN."""
    image = np.array([[0.0, 32.0, 40.0, 0.0]], np.float32)
    msg = conv.disparity_msg(image, 500.0, 0.06, 0.0, 63.0, 1.0 / 16, 1.0, "stereo_optical_frame")
    conv.check_disparity(msg)
    sent = conv.image_from_msg(msg.image, ["32FC1"])
    np.testing.assert_array_equal(sent, [[-1.0, 32.0, 40.0, -1.0]])
    msg.min_disparity = -2.0
    with pytest.raises(conv.MessageError, match="range"):
        conv.check_disparity(msg)


def test_input_refusals_log_the_first_on_each_topic_then_throttle_and_count(monkeypatch):
    from hybrid_vs.ros import common
    lines = []
    monkeypatch.setattr(common.rospy, "logwarn", lines.append)
    refusals = common.InputRefusals("node", period_s=60.0)
    for _ in range(3):
        refusals.refuse("/a", "NaN")
    refusals.refuse("/b", "wrong frame")
    assert refusals.total == 4
    assert lines == ["node: refused a message on /a: NaN", "node: refused a message on /b: wrong frame"]
    refusals.period_s = 0.0
    refusals.refuse("/a", "NaN")
    assert lines[-1].startswith("node: refused a message on /a: NaN (2 more refused on it")


def test_camera_info_and_image_size_checks_against_the_sensor():
    k = np.array([[365.0, 0.0, 256.0], [0.0, 365.0, 212.0], [0.0, 0.0, 1.0]])
    first = conv.camera_info_msg(512, 424, k, 1.0, "kinect1_ir_optical_frame")
    assert conv.check_camera_info(first, "kinect1_ir_optical_frame")[:2] == (512, 424)
    with pytest.raises(conv.MessageError,
                       match="in frame 'kinect1_ir_optical_frame', expected 'kinect2_ir_optical_frame'"):
        conv.check_camera_info(first, "kinect2_ir_optical_frame")
    other = conv.camera_info_msg(640, 480, k, 2.0, "kinect1_ir_optical_frame")
    conv.check_camera_info(other, "kinect1_ir_optical_frame")  # no sensor size known yet
    with pytest.raises(conv.MessageError, match="this sensor's is 512x424"):
        conv.check_camera_info(other, "kinect1_ir_optical_frame", first)
    conv.check_image_size(np.zeros((424, 512, 3), np.uint8), first)
    conv.check_image_size(np.zeros((10, 10), np.uint16), None)
    with pytest.raises(conv.MessageError, match="depth image of 64x48, camera_info says 512x424"):
        conv.check_image_size(np.zeros((48, 64), np.uint16), first, "depth image")
