<?xml version="1.0"?>
<package format="3">
  <name>hybrid_vs</name>
  <version>0.1.0</version>
  <description>
    Hybrid eye-to-hand / eye-in-hand visual servoing of an inverted UR10 to a moving target,
    after Cuevas-Velasquez et al., "Hybrid Multi-camera Visual Servoing to Moving Target"
    (IROS 2018): four Kinect v2 trackers with EtoH fusion, a wrist stereo tracker, a Master
    that switches between them, a segmented KDL replanner and a pybullet workcell simulator.
  </description>
  <maintainer email="hybrid-vs@example.org">hybrid_vs maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>actionlib_msgs</depend>
  <build_export_depend>message_runtime</build_export_depend>
  <exec_depend>message_runtime</exec_depend>

  <exec_depend>rospy</exec_depend>
  <exec_depend>actionlib</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>stereo_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>diagnostic_updater</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>python_orocos_kdl</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>message_filters</exec_depend>
  <exec_depend>rospkg</exec_depend>
  <exec_depend>rosgraph</exec_depend>
  <exec_depend>rosnode</exec_depend>
  <!-- the real drivers' messages: vendor/ has copies with the same md5sums where they are not installed -->
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>controller_manager_msgs</exec_depend>
  <exec_depend>ur_dashboard_msgs</exec_depend>
  <!-- Python libraries with a rosdep key; the pip-only ones (pybullet, ruckig, moderngl,
       embreex, rosbags, ray) are in requirements.txt and the README's "Installing". -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>roslaunch</test_depend>
  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
  </export>
</package>
