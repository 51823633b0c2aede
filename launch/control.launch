<?xml version="1.0"?>
<!-- The control workstation: the pybullet bridge (or, sim:=false, the safety node in front of the real driver), the robot model on tf, the
     calibrated sensor frames, the EinH stereo tracker, the Master and the segmented replanner.
     Included by workcell.launch; runnable on its own. -->
<launch>
  <arg name="scenario" default="idle" doc="scenario (config/scenarios.yaml): sets the tool and the targets"/>
  <arg name="tcp_speed_limit" default="0.25" doc="TCP speed limit, m/s"/>
  <arg name="sim" default="true" doc="true: start the pybullet bridge; false: expect the real UR driver and sensor drivers"/>
  <arg name="gui" default="false" doc="show the pybullet GUI"/>
  <arg name="real_time_factor" default="1.0" doc="simulated s per wall s (0: as fast as possible)"/>
  <arg name="lockstep" default="true" doc="true: the clock waits after each camera frame until its tracker has processed it, so that results do not depend on the CPU (config/sim.yaml lockstep)"/>
  <arg name="lockstep_processing" default="" doc="sim s a tracker has for each frame before the clock waits for it (lockstep); empty: config/sim.yaml lockstep.processing_s"/>
  <arg name="world" default="" doc="the simulated world: paper (the real cell's error sources, config/sim.yaml errors) or ideal (none of them); empty: config/sim.yaml's"/>
  <arg name="renderer" default="gl" doc="the simulated cameras' renderer: gl (OpenGL on the CPU) or tinyrenderer (pybullet's, the reference)"/>
  <arg name="seed" default="7" doc="the simulator's seed"/>
  <arg name="calibration_file" default="$(find hybrid_vs)/config/calibration.yaml" doc="sensor extrinsics"/>
  <arg name="build" default="-1" doc="the simulated cell as built (mount_error.seed), calibrated first (cached) and published in place of calibration_file; -1: the shipped build and calibration_file"/>
  <arg name="refinement" default="false" doc="refine the Kinects' frames online from the stereo while in EinH (calibration_publisher ~refine, config/refinement.yaml); ~save writes them"/>
  <arg name="refined_output" default="" doc="where calibration_publisher's ~save writes the refined calibration; empty: the calibration file it read (a build's: its sibling *-refined.yaml)"/>
  <arg name="perception" default="true" doc="start the stereo tracker (false: the bridge and the robot model only)"/>
  <arg name="servo" default="$(arg perception)" doc="start the Master and the replanner (false: the arm stays where it is)"/>
  <arg name="mode" default="hybrid" doc="hybrid (EtoH + EinH) | kinect_only (the Master stays in EtoH)"/>
  <arg name="waypoints" default="" doc="YAML list of [x, y, z] (m, world) replacing the demonstrator's waypoints; empty: the scenario's own"/>
  <arg name="kinematics_file" default="" doc="the arm's factory calibration as ur_calibration writes it (calibration_correction.launch target_filename): tf and the planner follow it; empty: the nominal kinematics"/>
  <arg name="tcp_file" default="" doc="the mounted tool's tip as the wrist stereo measured it (hybrid_vs.calibration.tcp; for a simulated build: python -m hybrid_vs.experiments.builds --build N --tcp TOOL): robot_description's tip (tf, the planner) and the bridge's model take it; empty: the tool's design tip"/>
  <arg name="command_interface" default="topic" doc="how the replanner sends its segments: topic (the trajectory controller's command, as the package's contract names it: a refused segment is noticed a second later) or action (follow_joint_trajectory: a refused segment is re-planned after a short back-off)"/>
  <arg name="driver_ns" default="/ur_driver" doc="sim:=false: the namespace of the UR driver's controllers, behind the safety node"/>
  <arg name="controller" default="" doc="segmented (the paper's method throughout) or hybrid (the velocity servo for the final approach, switching the driver's controllers); empty: config/velocity_servo.yaml's"/>
  <arg name="_check_controller" value="$(eval controller if controller in ('', 'segmented', 'hybrid') else int('invalid value for arg controller: ' + controller))"/>
  <arg name="staged" default="false" doc="true: the bridge runs the experiment stage (the sim/trial action; experiment.launch sets it)"/>
  <arg name="follow_speed" default="0" doc="the follow's stage: one speed, m/s (0: the scenario's speeds_mps)"/>
  <arg name="follow_duration" default="0" doc="the follow's stage: each path's length, s (0: the scenario's duration_s)"/>

  <param name="robot_description" command="$(find hybrid_vs)/scripts/workcell_description --scenario $(arg scenario) --kinematics '$(arg kinematics_file)' --tcp '$(arg tcp_file)'"/>

  <node if="$(arg sim)" name="pybullet_bridge" pkg="hybrid_vs" type="pybullet_bridge" output="screen" required="true"
       >
    <param name="scenario" value="$(arg scenario)"/>
    <param name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
    <param name="gui" value="$(arg gui)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)"/>
    <param name="lockstep" value="$(arg lockstep)"/>
    <param if="$(eval lockstep_processing != '')" name="lockstep_processing" value="$(arg lockstep_processing)"/>
    <param name="renderer" value="$(arg renderer)"/>
    <param name="world" value="$(arg world)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="build" value="$(arg build)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
    <param name="tcp_file" value="$(arg tcp_file)"/>
    <param name="staged" value="$(arg staged)"/>
    <param name="follow_speed" value="$(arg follow_speed)" type="double"/>
    <param name="follow_duration" value="$(arg follow_duration)" type="double"/>
    <rosparam if="$(eval waypoints != '')" param="waypoints" subst_value="true">$(arg waypoints)</rosparam>
  </node>

  <!-- On the real arm every command goes through the safety node (in sim the bridge checks). -->
  <node unless="$(arg sim)" name="safety" pkg="hybrid_vs" type="safety" output="screen" required="true">
    <param name="driver_ns" value="$(arg driver_ns)"/>
    <param name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
  </node>

  <node name="robot_state_publisher" pkg="robot_state_publisher" type="robot_state_publisher">
    <param name="publish_frequency" value="50.0"/>
  </node>

  <node name="calibration_publisher" pkg="hybrid_vs" type="calibration_publisher">
    <param name="calibration_file" value="$(arg calibration_file)"/>
    <param name="build" value="$(arg build)"/>
    <param name="world" value="$(arg world)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
    <param name="refine" value="$(arg refinement)"/>
    <param name="refined_output" value="$(arg refined_output)"/>
  </node>

  <node if="$(arg perception)" name="stereo_tracker" pkg="hybrid_vs" type="stereo_tracker" respawn="true" respawn_delay="1">
    <param name="scenario" value="$(arg scenario)"/>
    <param name="calibration_file" value="$(arg calibration_file)"/>
    <param name="build" value="$(arg build)"/>
    <param name="world" value="$(arg world)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
  </node>

  <node if="$(arg servo)" name="master" pkg="hybrid_vs" type="master" respawn="true" respawn_delay="1">
    <rosparam file="$(find hybrid_vs)/config/master.yaml" command="load"/>
    <param name="mode" value="$(arg mode)"/>
  </node>

  <node if="$(arg servo)" name="replanner" pkg="hybrid_vs" type="replanner" respawn="true" respawn_delay="1">
    <rosparam file="$(find hybrid_vs)/config/replanner.yaml" command="load"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="tcp_speed_limit" value="$(arg tcp_speed_limit)"/>
    <param name="command_interface" value="$(arg command_interface)"/>
    <param if="$(eval controller != '')" name="controller" value="$(arg controller)"/>
  </node>
</launch>
