<?xml version="1.0"?>
<!-- The sensors' calibration on a live cell (README "Calibration"): the marker at known
     locations for the Kinects, the AprilGrid for the reference Kinect, the hand-eye for the
     stereo sensor, collected from the live topics and /joint_states, the arm moved through the
     follow_joint_trajectory action. Writes output (config/calibration.yaml by default) and its
     JSON report, then ends.
     sim:=true: the pybullet bridge stands in for the cell and places the targets itself.
     sim:=false: next to the real drivers (real.launch's, with ur_robot_driver in driver_ns behind
     the safety node started here); the operator places the marker where the log says and
     confirms each step with `rosservice call /calibrate_cell/confirm`.
     tcp_tool:=TOOL: that tool is mounted, and after the calibration (or, with tcp_only:=true,
     on calibration_file without calibrating again) the marker is held against its tip and the
     tip as the stereo sees it is written to tcp_output (hybrid_vs.calibration.tcp; for
     workcell.launch's tcp_file). -->
<launch>
  <arg name="sim" default="true" doc="true: the simulated cell; false: the real drivers' topics"/>
  <arg name="output" default="$(find hybrid_vs)/config/calibration.yaml" doc="the calibration YAML to write"/>
  <arg name="report" default="" doc="its JSON report (empty: next to output, .json)"/>
  <arg name="locations" default="24" doc="marker locations for the Kinects"/>
  <arg name="poses" default="10" doc="arm poses for the stereo sensor (3 to 12)"/>
  <arg name="frames_per_location" default="1" doc="Kinect frames averaged at each marker location"/>
  <arg name="frames_per_pose" default="1" doc="stereo frames averaged at each arm pose"/>
  <arg name="pattern_seed" default="0" doc="seed of the marker locations' pattern"/>
  <arg name="stereo_depth_scale" default="true" doc="write the stereo mount fitted with a depth scale and that scale (false: the rigid mount; see scripts/calibrate --help)"/>
  <arg name="kinect_fit" default="bundle" doc="how the Kinects are registered: bundle (poses and depth corrections in one fit) or rigid (the paper's method)"/>
  <arg name="auto_confirm" default="$(arg sim)" doc="answer every operator question yes (the simulator)"/>
  <arg name="targets" default="[marker]" doc="sim:=false: the calibration targets the operator has (YAML list; add ball to measure its stereo centre offset)"/>
  <arg name="tcp_speed_limit" default="0.25" doc="TCP speed limit, m/s (start lower for a first motion on the real cell)"/>
  <arg name="kinematics_file" default="" doc="the arm's factory calibration (ur_calibration's kinematics file); empty: nominal"/>
  <arg name="driver_ns" default="/ur_driver" doc="sim:=false: the namespace ur_robot_driver runs in"/>
  <arg name="seed" default="7" doc="sim:=true: the simulator's seed"/>
  <arg name="world" default="" doc="sim:=true: paper | ideal; empty: config/sim.yaml's"/>
  <arg name="build" default="-1" doc="sim:=true: the cell as built (mount_error.seed); -1: config/sim.yaml's"/>
  <arg name="ready_timeout" default="120" doc="wall s for every input to arrive"/>
  <arg name="tcp_tool" default="" doc="measure this tool's tip with the stereo (touch, pointer, straw, gripper; mounted for the calibration); empty: none"/>
  <arg name="tcp_output" default="" doc="the tip's YAML (empty: next to output, OUTPUT_tcp_TOOL.yaml)"/>
  <arg name="tcp_only" default="false" doc="true: measure the tip only, on calibration_file (the cell is not calibrated again)"/>
  <arg name="calibration_file" default="$(find hybrid_vs)/config/calibration.yaml" doc="tcp_only:=true: the calibration the tip is measured on"/>
  <arg name="end_with_calibration" default="true" doc="end the launch when the calibration ends (false: keep the cell running)"/>

  <arg name="_check_sim" value="$(eval str(sim).lower() if str(sim).lower() in ('true', 'false') else int('invalid value for arg sim: ' + str(sim)))"/>
  <arg name="_check_poses" value="$(eval poses if str(poses).isdigit() and 3 &lt;= int(poses) &lt;= 12 else int('invalid value for arg poses (3 to 12): ' + str(poses)))"/>

  <param name="/use_sim_time" value="$(arg sim)"/>
  <param if="$(eval tcp_tool == '')" name="robot_description" command="$(find hybrid_vs)/scripts/workcell_description --scenario idle --kinematics '$(arg kinematics_file)'"/>
  <param unless="$(eval tcp_tool == '')" name="robot_description" command="$(find hybrid_vs)/scripts/workcell_description --tool '$(arg tcp_tool)' --kinematics '$(arg kinematics_file)'"/>

  <node if="$(arg sim)" name="pybullet_bridge" pkg="hybrid_vs" type="pybullet_bridge" output="screen" required="true">
    <param name="scenario" value="idle"/>
    <param name="tool" value="$(arg tcp_tool)"/>
    <param name="calibration" value="true"/>
    <param name="real_time_factor" value="0.0"/>
    <param name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="world" value="$(arg world)"/>
    <param name="build" value="$(arg build)"/>
  </node>
  <node unless="$(arg sim)" name="safety" pkg="hybrid_vs" type="safety" output="screen" required="true">
    <param name="driver_ns" value="$(arg driver_ns)"/>
    <param name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
  </node>

  <node name="calibrate_cell" pkg="hybrid_vs" type="calibrate_cell" output="screen" required="$(arg end_with_calibration)">
    <param name="output" value="$(arg output)"/>
    <param name="report" value="$(arg report)"/>
    <param name="locations" value="$(arg locations)"/>
    <param name="poses" value="$(arg poses)"/>
    <param name="frames_per_location" value="$(arg frames_per_location)"/>
    <param name="frames_per_pose" value="$(arg frames_per_pose)"/>
    <param name="pattern_seed" value="$(arg pattern_seed)"/>
    <param name="stereo_depth_scale" value="$(arg stereo_depth_scale)"/>
    <param name="kinect_fit" value="$(arg kinect_fit)"/>
    <param name="sim" value="$(arg sim)"/>
    <param name="auto_confirm" value="$(arg auto_confirm)"/>
    <rosparam param="targets" subst_value="true">$(arg targets)</rosparam>
    <param name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
    <param name="ready_timeout" value="$(arg ready_timeout)"/>
    <param name="tcp_tool" value="$(arg tcp_tool)"/>
    <param name="tcp_output" value="$(arg tcp_output)"/>
    <param name="tcp_only" value="$(arg tcp_only)"/>
    <param name="calibration_file" value="$(arg calibration_file)"/>
  </node>
</launch>
