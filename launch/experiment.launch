<?xml version="1.0"?>
<!-- An experiment through the whole ROS graph: the workcell with the experiments' demonstrator
     and the experiment runner, which is required, so the launch ends with the experiment.
     Writes results_dir/summary.json and results_dir/trials.csv. The servoing experiments run
     experiment_runner; the tracking experiments run tracking_runner, with no Master and no
     replanner (the bridge's stage moves the arm); the follow experiment runs follow_runner. -->
<launch>
  <arg name="scenario" default="ball" doc="the experiment: ball | bullseye | straw | hand (servoing) | follow (the ball carried round a circle and a figure eight) | tracking_etoh | tracking_einh | tracking_etoh_corners (tracking)"/>
  <arg name="mode" default="hybrid" doc="hybrid | kinect_only"/>
  <arg name="trials" default="22" doc="trials (servoing actions, or the tracking experiments' legs, viewpoints or holds; the scenario says how they cycle through waypoints, locations and start poses)"/>
  <arg name="seed" default="7" doc="the simulator's seed"/>
  <arg name="build" default="-1" doc="the simulated cell as built (mount_error.seed), calibrated first (cached) and published in place of calibration_file; -1: the shipped build and calibration_file"/>
  <arg name="results_dir" default="$(env HOME)/.ros/hybrid_vs_results" doc="where summary.json, trials.csv and the bag go"/>
  <arg name="tcp_speed_limit" default="0.25" doc="TCP speed limit, m/s"/>
  <arg name="real_time_factor" default="0.0" doc="simulated s per wall s (0: as fast as the machine allows; results are on sim time)"/>
  <arg name="lockstep" default="true" doc="true: the clock waits after each camera frame until its tracker has processed it, so that results do not depend on the CPU (config/sim.yaml lockstep)"/>
  <arg name="lockstep_processing" default="" doc="sim s a tracker has for each frame before the clock waits for it (lockstep); empty: config/sim.yaml lockstep.processing_s"/>
  <arg name="world" default="" doc="the simulated world: paper (the real cell's error sources, config/sim.yaml errors) or ideal (none of them); empty: config/sim.yaml's"/>
  <arg name="renderer" default="gl" doc="the simulated cameras' renderer: gl (OpenGL on the CPU) or tinyrenderer (pybullet's, the reference)"/>
  <arg name="waypoints" default="" doc="YAML list of [x, y, z] (m, world) replacing the scenario's waypoints"/>
  <arg name="controller" default="" doc="segmented (the paper's method throughout) or hybrid (the velocity servo for the final approach); empty: config/velocity_servo.yaml's"/>
  <arg name="kinematics_file" default="" doc="the arm's factory calibration (ur_calibration's format; for a simulated build: python -m hybrid_vs.experiments.builds --build N --factory-kinematics FILE): tf, the planner and the build's calibration follow it; empty: the nominal kinematics"/>
  <arg name="tcp_file" default="" doc="the mounted tool's tip as the wrist stereo measured it (hybrid_vs.calibration.tcp; for a simulated build: python -m hybrid_vs.experiments.builds --build N --tcp TOOL): robot_description's tip (tf, the planner) and the bridge's model take it; empty: the tool's design tip"/>
  <arg name="command_interface" default="topic" doc="how the replanner sends its segments: topic (the trajectory controller's command) or action (follow_joint_trajectory)"/>
  <arg name="record" default="false" doc="record the experiment topics, /tf and /joint_states to a bag in results_dir"/>
  <arg name="rviz" default="false" doc="open rviz"/>
  <arg name="wall_timeout" default="3600" doc="s of wall time after which the runner gives up"/>
  <arg name="resume" default="false" doc="keep the finished trials of an interrupted run in results_dir (same scenario, mode, seed) and run the rest"/>
  <arg name="speed" default="0" doc="follow: one speed, m/s (0: the scenario's speeds_mps)"/>
  <arg name="follow_duration" default="0" doc="follow: each path's scored length, s (0: the scenario's duration_s, 60)"/>
  <arg name="runner_required" default="true" doc="the launch ends with the runner (false for rostest, whose test node ends it)"/>

  <arg name="_check_scenario" value="$(eval scenario if scenario in ('ball', 'bullseye', 'straw', 'hand', 'follow', 'tracking_etoh', 'tracking_einh', 'tracking_etoh_corners') else int('invalid value for arg scenario (experiment.launch runs ball, bullseye, straw, hand, follow, tracking_etoh, tracking_einh or tracking_etoh_corners): ' + scenario))"/>

  <include file="$(find hybrid_vs)/launch/workcell.launch">
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="build" value="$(arg build)"/>
    <arg name="results_dir" value="$(arg results_dir)"/>
    <arg name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
    <arg name="lockstep_processing" value="$(arg lockstep_processing)"/>
    <arg name="renderer" value="$(arg renderer)"/>
    <arg name="world" value="$(arg world)"/>
    <arg name="waypoints" value="$(arg waypoints)"/>
    <arg name="record" value="$(arg record)"/>
    <arg name="controller" value="$(arg controller)"/>
    <arg name="command_interface" value="$(arg command_interface)"/>
    <arg name="kinematics_file" value="$(arg kinematics_file)"/>
    <arg name="tcp_file" value="$(arg tcp_file)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="staged" value="true"/>
    <arg name="follow_speed" value="$(arg speed)"/>
    <arg name="follow_duration" value="$(arg follow_duration)"/>
    <arg name="servo" value="$(eval not scenario.startswith('tracking_'))"/>
  </include>

  <node unless="$(eval scenario.startswith('tracking_') or scenario == 'follow')" name="experiment_runner" pkg="hybrid_vs" type="experiment_runner" output="screen" required="$(arg runner_required)">
    <param name="scenario" value="$(arg scenario)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="trials" value="$(arg trials)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="build" value="$(arg build)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
    <param name="results_dir" value="$(arg results_dir)"/>
    <param name="wall_timeout" value="$(arg wall_timeout)"/>
    <param name="resume" value="$(arg resume)"/>
    <param name="controller" value="$(arg controller)"/>
  </node>
  <node if="$(eval scenario == 'follow')" name="follow_runner" pkg="hybrid_vs" type="follow_runner" output="screen" required="$(arg runner_required)">
    <param name="mode" value="$(arg mode)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="build" value="$(arg build)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
    <param name="controller" value="$(arg controller)"/>
    <param name="speed" value="$(arg speed)" type="double"/>
    <param name="duration" value="$(arg follow_duration)" type="double"/>
    <param name="tcp_speed_limit" value="$(arg tcp_speed_limit)" type="double"/>
    <param name="results_dir" value="$(arg results_dir)"/>
    <param name="wall_timeout" value="$(arg wall_timeout)"/>
  </node>
  <node if="$(eval scenario.startswith('tracking_'))" name="tracking_runner" pkg="hybrid_vs" type="tracking_runner" output="screen" required="$(arg runner_required)">
    <param name="scenario" value="$(arg scenario)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="trials" value="$(arg trials)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="build" value="$(arg build)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
    <param name="results_dir" value="$(arg results_dir)"/>
    <param name="wall_timeout" value="$(arg wall_timeout)"/>
    <param name="resume" value="$(arg resume)"/>
  </node>
</launch>
