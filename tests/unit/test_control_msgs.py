"""vendor/control_msgs, vendor/controller_manager_msgs and vendor/ur_dashboard_msgs generate the
same messages as control_msgs 1.5.2, ros_control's controller_manager_msgs 0.20.0 and
ur_robot_driver's ur_dashboard_msgs (../shared/DRIVERS.md): each md5sum equals the one genmsg
computes from the upstream definition, so the real trajectory controller's action server, the
real controller manager and the real driver's safety mode interoperate with our nodes."""
from __future__ import annotations

from pathlib import Path

import control_msgs.msg as control_msgs  # built by the workspace from vendor/control_msgs
import genmsg
import genmsg.msg_loader as loader
import pytest

# control_msgs 1.5.2's definitions, fields only (ros-controls/control_msgs, control_msgs/msg and
# control_msgs/action/FollowJointTrajectory.action split into goal, result and feedback).
UPSTREAM = {
    "JointTolerance": "string name\nfloat64 position\nfloat64 velocity\nfloat64 acceleration\n",
    "JointTrajectoryControllerState": (
        "Header header\nstring[] joint_names\ntrajectory_msgs/JointTrajectoryPoint desired\n"
        "trajectory_msgs/JointTrajectoryPoint actual\ntrajectory_msgs/JointTrajectoryPoint error\n"),
    "FollowJointTrajectoryGoal": (
        "trajectory_msgs/JointTrajectory trajectory\nJointTolerance[] path_tolerance\n"
        "JointTolerance[] goal_tolerance\nduration goal_time_tolerance\n"),
    "FollowJointTrajectoryResult": (
        "int32 error_code\nint32 SUCCESSFUL = 0\nint32 INVALID_GOAL = -1\nint32 INVALID_JOINTS = -2\n"
        "int32 OLD_HEADER_TIMESTAMP = -3\nint32 PATH_TOLERANCE_VIOLATED = -4\nint32 GOAL_TOLERANCE_VIOLATED = -5\n"
        "string error_string\n"),
    "FollowJointTrajectoryFeedback": (
        "Header header\nstring[] joint_names\ntrajectory_msgs/JointTrajectoryPoint desired\n"
        "trajectory_msgs/JointTrajectoryPoint actual\ntrajectory_msgs/JointTrajectoryPoint error\n"),
}


def upstream_md5(name: str, folder: Path) -> str:
    for other, text in UPSTREAM.items():
        (folder / f"{other}.msg").write_text(text)
    search = {pkg: [f"/usr/share/{pkg}/msg"] for pkg in ("std_msgs", "geometry_msgs", "trajectory_msgs")}
    search["control_msgs"] = [str(folder)]
    context = loader.MsgContext.create_default()
    spec = loader.load_msg_by_type(context, f"control_msgs/{name}", search)
    loader.load_depends(context, spec, search)
    return genmsg.compute_md5(context, spec)


@pytest.mark.parametrize("name", sorted(UPSTREAM))
def test_the_md5sum_is_control_msgs_own(name, tmp_path):
    generated = getattr(control_msgs, name)
    assert generated._type == f"control_msgs/{name}"
    assert generated._md5sum == upstream_md5(name, tmp_path)


def test_the_action_wraps_them():
    action = control_msgs.FollowJointTrajectoryAction
    assert action._slot_types == ["control_msgs/FollowJointTrajectoryActionGoal",
                                  "control_msgs/FollowJointTrajectoryActionResult",
                                  "control_msgs/FollowJointTrajectoryActionFeedback"]
    assert control_msgs.FollowJointTrajectoryResult.GOAL_TOLERANCE_VIOLATED == -5


# ur_dashboard_msgs/SafetyMode as Universal_Robots_ROS_Driver defines it (ur_dashboard_msgs/msg/SafetyMode.msg)
SAFETY_MODE = ("uint8 NORMAL=1\nuint8 REDUCED=2\nuint8 PROTECTIVE_STOP=3\nuint8 RECOVERY=4\nuint8 SAFEGUARD_STOP=5\n"
               "uint8 SYSTEM_EMERGENCY_STOP=6\nuint8 ROBOT_EMERGENCY_STOP=7\nuint8 VIOLATION=8\nuint8 FAULT=9\n"
               "uint8 VALIDATE_JOINT_ID=10\nuint8 UNDEFINED_SAFETY_MODE=11\nuint8 AUTOMATIC_MODE_SAFEGUARD_STOP=12\n"
               "uint8 SYSTEM_THREE_POSITION_ENABLING_STOP=13\n\nuint8 mode\n")


def test_the_safety_mode_is_ur_dashboard_msgs_own(tmp_path):
    from ur_dashboard_msgs.msg import SafetyMode  # built by the workspace from vendor/ur_dashboard_msgs
    (tmp_path / "SafetyMode.msg").write_text(SAFETY_MODE)
    context = loader.MsgContext.create_default()
    spec = loader.load_msg_by_type(context, "ur_dashboard_msgs/SafetyMode", {"ur_dashboard_msgs": [str(tmp_path)]})
    assert SafetyMode._md5sum == genmsg.compute_md5(context, spec)
    assert (SafetyMode.NORMAL, SafetyMode.PROTECTIVE_STOP) == (1, 3)


# controller_manager_msgs 0.20.0's definitions (ros-controls/ros_control, ROS Noetic), fields only
CONTROLLER_MANAGER = {
    "msg/HardwareInterfaceResources.msg": "string hardware_interface\nstring[] resources\n",
    "msg/ControllerState.msg": ("string name\nstring state\nstring type\n"
                                "controller_manager_msgs/HardwareInterfaceResources[] claimed_resources\n"),
    "srv/SwitchController.srv": ("string[] start_controllers\nstring[] stop_controllers\nint32 strictness\n"
                                 "int32 BEST_EFFORT=1\nint32 STRICT=2\nbool start_asap\nfloat64 timeout\n---\n"
                                 "bool ok\n"),
    "srv/ListControllers.srv": "---\nControllerState[] controller\n",
}


@pytest.mark.parametrize("name", ["SwitchController", "ListControllers"])
def test_the_services_are_controller_manager_msgs_own(name, tmp_path):
    import controller_manager_msgs.srv as srvs  # built by the workspace from vendor/controller_manager_msgs
    for path, text in CONTROLLER_MANAGER.items():
        (tmp_path / path).parent.mkdir(exist_ok=True)
        (tmp_path / path).write_text(text)
    search = {"controller_manager_msgs": [str(tmp_path / "msg")]}
    context = loader.MsgContext.create_default()
    spec = loader.load_srv_by_type(context, f"controller_manager_msgs/{name}", {"controller_manager_msgs":
                                                                                [str(tmp_path / "srv")]})
    loader.load_depends(context, spec.request, search)
    loader.load_depends(context, spec.response, search)
    generated = getattr(srvs, name)
    assert generated._type == f"controller_manager_msgs/{name}"
    assert generated._md5sum == genmsg.compute_md5(context, spec)
    assert srvs.SwitchControllerRequest.STRICT == 2
