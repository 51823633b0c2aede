<?xml version="1.0"?>
<!-- The whole workcell: the simulator (sim:=true) or the real drivers' topics (sim:=false), the
     robot model on tf, the calibrated sensor frames, and optionally rviz and a recording. -->
<launch>
  <arg name="scenario" default="ball" doc="ball | bullseye | straw | hand | follow | tracking_etoh | tracking_einh | tracking_etoh_corners | idle"/>
  <arg name="mode" default="hybrid" doc="hybrid (EtoH + EinH) | kinect_only (the Master stays in EtoH)"/>
  <arg name="tcp_speed_limit" default="0.25" doc="TCP speed limit, m/s (ISO 10218 reduced speed: a person shares the cell)"/>
  <arg name="sim" default="true" doc="true: the pybullet bridge stands in for the UR10 and the sensors; false: the real drivers' topics"/>
  <arg name="rviz" default="false" doc="open rviz with rviz/workcell.rviz"/>
  <arg name="record" default="false" doc="record the experiment topics, /tf and /joint_states to a bag in results_dir"/>
  <arg name="results_dir" default="$(env HOME)/.ros/hybrid_vs_results" doc="where recordings and results go"/>
  <arg name="etoh_machine" default="localhost" doc="host of the Kinect trackers and EtoH fusion (the paper's first workstation)"/>
  <arg name="control_machine" default="localhost" doc="host of the Master, replanner, stereo tracker and driver/bridge (the second workstation)"/>
  <arg name="gui" default="false" doc="show the pybullet GUI (needs a display)"/>
  <arg name="real_time_factor" default="1.0" doc="simulated s per wall s; 0 runs the simulator as fast as it can"/>
  <arg name="lockstep" default="true" doc="true: the clock waits after each camera frame until its tracker has processed it, so that results do not depend on the CPU (config/sim.yaml lockstep)"/>
  <arg name="lockstep_processing" default="" doc="sim s a tracker has for each frame before the clock waits for it (lockstep); empty: config/sim.yaml lockstep.processing_s"/>
  <arg name="world" default="" doc="the simulated world: paper (the real cell's error sources, config/sim.yaml errors) or ideal (none of them); empty: config/sim.yaml's"/>
  <arg name="renderer" default="gl" doc="the simulated cameras' renderer: gl (OpenGL on the CPU) or tinyrenderer (pybullet's, the reference)"/>
  <arg name="seed" default="7" doc="the simulator's seed (hidden mount errors, noise)"/>
  <arg name="calibration_file" default="$(find hybrid_vs)/config/calibration.yaml" doc="sensor extrinsics published on /tf_static"/>
  <arg name="kinematics_file" default="" doc="the arm's factory calibration (ur_calibration's kinematics file); empty: nominal"/>
  <arg name="tcp_file" default="" doc="the mounted tool's tip as the wrist stereo measured it (hybrid_vs.calibration.tcp; for a simulated build: python -m hybrid_vs.experiments.builds --build N --tcp TOOL): robot_description's tip (tf, the planner) and the bridge's model take it; empty: the tool's design tip"/>
  <arg name="driver_ns" default="/ur_driver" doc="sim:=false: the namespace ur_robot_driver runs in, behind the safety node"/>
  <arg name="command_interface" default="topic" doc="the replanner's segments: topic (the trajectory controller's command) or action (follow_joint_trajectory)"/>
  <arg name="refinement" default="false" doc="refine the Kinects' frames online from the stereo while in EinH (control.launch)"/>
  <arg name="refined_output" default="" doc="where calibration_publisher's ~save writes the refined calibration (control.launch)"/>
  <arg name="build" default="-1" doc="the simulated cell as built (mount_error.seed), calibrated first (cached) and published in place of calibration_file; -1: the shipped build and calibration_file"/>
  <arg name="waypoints" default="" doc="YAML list of [x, y, z] (m, world) for the demonstrator; empty: the scenario's own"/>
  <arg name="controller" default="" doc="segmented (the paper's method throughout) or hybrid (the velocity servo for the final approach); empty: config/velocity_servo.yaml's"/>
  <arg name="staged" default="false" doc="true: the bridge runs the experiment stage for experiment_runner (experiment.launch sets it)"/>
  <arg name="follow_speed" default="0" doc="the follow's stage: one speed, m/s (0: the scenario's speeds_mps; experiment.launch sets it)"/>
  <arg name="follow_duration" default="0" doc="the follow's stage: each path's length, s (0: the scenario's duration_s)"/>
  <arg name="servo" default="true" doc="start the Master and the replanner (false: the arm moves only when told, as in the tracking experiments)"/>

  <!-- Invalid values end the launch with an error naming the arg and the value. -->
  <arg name="_check_scenario" value="$(eval scenario if scenario in ('ball', 'bullseye', 'straw', 'hand', 'follow', 'tracking_etoh', 'tracking_einh', 'tracking_etoh_corners', 'idle') else int('invalid value for arg scenario: ' + scenario))"/>
  <arg name="_check_mode" value="$(eval mode if mode in ('hybrid', 'kinect_only') else int('invalid value for arg mode: ' + mode))"/>
  <arg name="_check_tcp_speed_limit" value="$(eval tcp_speed_limit if 0.0 &lt; float(tcp_speed_limit) &lt;= 1.0 else int('invalid value for arg tcp_speed_limit (0 to 1 m/s): ' + str(tcp_speed_limit)))"/>
  <arg name="_check_world" value="$(eval world if world in ('', 'paper', 'ideal') else int('invalid value for arg world: ' + world))"/>
  <arg name="_check_renderer" value="$(eval renderer if renderer in ('gl', 'tinyrenderer') else int('invalid value for arg renderer: ' + renderer))"/>
  <arg name="_check_build" value="$(eval build if str(build).lstrip('-').isdigit() and int(build) &gt;= -1 else int('invalid value for arg build (an integer, -1 or more): ' + str(build)))"/>
  <arg name="_check_sim" value="$(eval str(sim).lower() if str(sim).lower() in ('true', 'false') else int('invalid value for arg sim: ' + str(sim)))"/>

  <param name="/use_sim_time" value="$(arg sim)"/>

  <!-- The paper's two workstations. A machine declared default="true" takes the nodes after it. -->
  <machine name="etoh" address="$(arg etoh_machine)" env-loader="$(find hybrid_vs)/scripts/env_loader.sh" default="true"/>

  <include file="$(find hybrid_vs)/launch/etoh.launch">
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="calibration_file" value="$(arg calibration_file)"/>
    <arg name="build" value="$(arg build)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="kinematics_file" value="$(arg kinematics_file)"/>
  </include>

  <!-- Everything after this runs on the control machine. -->
  <machine name="control" address="$(arg control_machine)" env-loader="$(find hybrid_vs)/scripts/env_loader.sh" default="true"/>
  <include file="$(find hybrid_vs)/launch/control.launch">
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
    <arg name="sim" value="$(arg sim)"/>
    <arg name="gui" value="$(arg gui)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
    <arg name="lockstep_processing" value="$(arg lockstep_processing)"/>
    <arg name="renderer" value="$(arg renderer)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="calibration_file" value="$(arg calibration_file)"/>
    <arg name="kinematics_file" value="$(arg kinematics_file)"/>
    <arg name="tcp_file" value="$(arg tcp_file)"/>
    <arg name="driver_ns" value="$(arg driver_ns)"/>
    <arg name="command_interface" value="$(arg command_interface)"/>
    <arg name="controller" value="$(arg controller)"/>
    <arg name="build" value="$(arg build)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="waypoints" value="$(arg waypoints)"/>
    <arg name="staged" value="$(arg staged)"/>
    <arg name="follow_speed" value="$(arg follow_speed)"/>
    <arg name="follow_duration" value="$(arg follow_duration)"/>
    <arg name="servo" value="$(arg servo)"/>
    <arg name="refinement" value="$(arg refinement)"/>
    <arg name="refined_output" value="$(arg refined_output)"/>
  </include>

  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find hybrid_vs)/rviz/workcell.rviz" machine="control"/>

  <node if="$(arg record)" name="recorder" pkg="rosbag" type="record" machine="control"
        args="--lz4 -o $(arg results_dir)/hybrid_vs /tf /tf_static /joint_states /clock /sim/target_truth /kinect1/target /kinect2/target /kinect3/target /kinect4/target /etoh/target /einh/target /scaled_pos_joint_traj_controller/command /scaled_pos_joint_traj_controller/follow_joint_trajectory/goal /scaled_pos_joint_traj_controller/follow_joint_trajectory/result /joint_group_vel_controller/command /diagnostics /master/mode /master/target /master/target_lost /master/etoh_cameras /replanner/goal /sim/goal_truth /sim/tip_truth /sim/demonstrator/arrived /sim/trial/goal /sim/trial/result /replanner/enabled /experiment/info /experiment/trial"/>
</launch>
