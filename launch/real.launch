<?xml version="1.0"?>
<!-- The stack on the real cell (README "On the real cell"): the four kinect2_bridge instances,
     ur_robot_driver in its own namespace behind the safety node, a stereo camera driver with
     stereo_image_proc, and workcell.launch with sim:=false (and rviz). drivers:=false starts
     only the package's nodes (the drivers run elsewhere, or the launch-file check); stack:=false
     only the drivers (for calibrate.launch sim:=false). -->
<launch>
  <arg name="scenario" default="ball" doc="ball | bullseye | straw | hand | tracking_etoh | tracking_einh | idle"/>
  <arg name="mode" default="hybrid" doc="hybrid | kinect_only"/>
  <arg name="tcp_speed_limit" default="0.25" doc="TCP speed limit, m/s (ISO 10218 reduced speed; start lower for a first motion)"/>
  <arg name="robot_ip" default="" doc="the UR10's IP address (required with drivers:=true)"/>
  <arg name="kinematics_file" default="" doc="the arm's factory calibration (ur_calibration calibration_correction.launch target_filename): given to the driver and to the planner's model"/>
  <arg name="tcp_file" default="" doc="the mounted tool's tip as the wrist stereo measured it (hybrid_vs.calibration.tcp, on this cell's calibration): robot_description's tip (tf, the planner) takes it; empty: the tool's design tip"/>
  <arg name="calibration_file" default="$(find hybrid_vs)/config/calibration.yaml" doc="the sensors' extrinsics (kinect{i}_ir_optical_frame in world, stereo_optical_frame in tool0)"/>
  <arg name="kinect1_serial" default="" doc="kinect2_bridge's sensor serial for kinect1 (empty: the default device)"/>
  <arg name="kinect2_serial" default="" doc="kinect2_bridge's sensor serial for kinect2"/>
  <arg name="kinect3_serial" default="" doc="kinect2_bridge's sensor serial for kinect3"/>
  <arg name="kinect4_serial" default="" doc="kinect2_bridge's sensor serial for kinect4"/>
  <arg name="stereo_driver" default="" doc="a launch file starting the stereo camera's driver in namespace stereo (left/right image_raw and camera_info); empty: it runs elsewhere"/>
  <arg name="drivers" default="true" doc="start the drivers here"/>
  <arg name="stack" default="true" doc="start the package's nodes (false: the drivers only, for calibrate.launch sim:=false)"/>
  <arg name="command_interface" default="topic" doc="the replanner's segments: topic, or action (follow_joint_trajectory through the safety node)"/>
  <arg name="driver_ns" default="/ur_driver" doc="the namespace ur_robot_driver runs in, behind the safety node"/>
  <arg name="controller" default="" doc="segmented (the paper's method) or hybrid (the velocity servo for the final approach, on the driver's joint_group_vel_controller); empty: config/velocity_servo.yaml's (segmented)"/>
  <arg name="rviz" default="true" doc="open rviz with rviz/workcell.rviz"/>
  <arg name="record" default="false" doc="record the experiment topics to a bag in results_dir"/>
  <arg name="results_dir" default="$(env HOME)/.ros/hybrid_vs_results" doc="where recordings and results go"/>

  <arg name="_check_robot_ip" value="$(eval robot_ip if robot_ip or not drivers else int('invalid value for arg robot_ip (required with drivers:=true): ' + repr(robot_ip)))"/>

  <group if="$(arg drivers)">
    <!-- ur_robot_driver in its own namespace: nothing reaches its controllers but through the
         safety node, which relays its joint states and state topics to the graph. -->
    <group ns="$(arg driver_ns)">
      <include file="$(find ur_robot_driver)/launch/ur10_bringup.launch">
        <arg name="robot_ip" value="$(arg robot_ip)"/>
        <arg if="$(eval kinematics_file != '')" name="kinematics_config" value="$(arg kinematics_file)"/>
      </include>
    </group>
    <!-- The Kinects: their sd topics in kinect{i}_ir_optical_frame; no tf of their own
         (publish_tf false: the calibration publishes their frames). -->
    <include file="$(find kinect2_bridge)/launch/kinect2_bridge.launch">
      <arg name="base_name" value="kinect1"/>
      <arg name="sensor" value="$(arg kinect1_serial)"/>
      <arg name="publish_tf" value="false"/>
    </include>
    <include file="$(find kinect2_bridge)/launch/kinect2_bridge.launch">
      <arg name="base_name" value="kinect2"/>
      <arg name="sensor" value="$(arg kinect2_serial)"/>
      <arg name="publish_tf" value="false"/>
    </include>
    <include file="$(find kinect2_bridge)/launch/kinect2_bridge.launch">
      <arg name="base_name" value="kinect3"/>
      <arg name="sensor" value="$(arg kinect3_serial)"/>
      <arg name="publish_tf" value="false"/>
    </include>
    <include file="$(find kinect2_bridge)/launch/kinect2_bridge.launch">
      <arg name="base_name" value="kinect4"/>
      <arg name="sensor" value="$(arg kinect4_serial)"/>
      <arg name="publish_tf" value="false"/>
    </include>
    <!-- The wrist stereo: its driver, then stereo_image_proc with its defaults (min_disparity 0). -->
    <include if="$(eval stereo_driver != '')" file="$(arg stereo_driver)"/>
    <node ns="stereo" name="stereo_image_proc" pkg="stereo_image_proc" type="stereo_image_proc"/>
  </group>

  <include if="$(arg stack)" file="$(find hybrid_vs)/launch/workcell.launch">
    <arg name="sim" value="false"/>
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
    <arg name="calibration_file" value="$(arg calibration_file)"/>
    <arg name="kinematics_file" value="$(arg kinematics_file)"/>
    <arg name="tcp_file" value="$(arg tcp_file)"/>
    <arg name="driver_ns" value="$(arg driver_ns)"/>
    <arg name="command_interface" value="$(arg command_interface)"/>
    <arg name="controller" value="$(arg controller)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="record" value="$(arg record)"/>
    <arg name="results_dir" value="$(arg results_dir)"/>
  </include>
</launch>
