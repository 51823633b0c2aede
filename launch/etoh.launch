<?xml version="1.0"?>
<!-- The EtoH workstation: one tracker per Kinect and the EtoH fusion. Included by
     workcell.launch (on the etoh machine); runnable on its own. -->
<launch>
  <arg name="scenario" default="ball" doc="scenario (config/scenarios.yaml): sets the target profile"/>
  <arg name="fusion_max_age" default="0.5" doc="s: detections older than this are dropped by fusion"/>
  <arg name="calibration_file" default="$(find hybrid_vs)/config/calibration.yaml" doc="the Kinects' depth corrections (depth_corrections) are read from it"/>
  <arg name="build" default="-1" doc="the simulated cell as built: its cached calibration's depth corrections in place of calibration_file's; -1: calibration_file"/>
  <arg name="world" default="" doc="the simulated world whose shipped calibration a build of -1 reads: paper, ideal; empty: config/sim.yaml's"/>
  <arg name="kinematics_file" default="" doc="with a build: the arm's factory calibration its calibration was measured on; empty: the nominal kinematics"/>

  <node name="kinect1_tracker" pkg="hybrid_vs" type="kinect_tracker" respawn="true" respawn_delay="1">
    <param name="camera" value="kinect1"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="calibration_file" value="$(arg calibration_file)"/>
    <param name="build" value="$(arg build)"/>
    <param name="world" value="$(arg world)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
  </node>
  <node name="kinect2_tracker" pkg="hybrid_vs" type="kinect_tracker" respawn="true" respawn_delay="1">
    <param name="camera" value="kinect2"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="calibration_file" value="$(arg calibration_file)"/>
    <param name="build" value="$(arg build)"/>
    <param name="world" value="$(arg world)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
  </node>
  <node name="kinect3_tracker" pkg="hybrid_vs" type="kinect_tracker" respawn="true" respawn_delay="1">
    <param name="camera" value="kinect3"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="calibration_file" value="$(arg calibration_file)"/>
    <param name="build" value="$(arg build)"/>
    <param name="world" value="$(arg world)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
  </node>
  <node name="kinect4_tracker" pkg="hybrid_vs" type="kinect_tracker" respawn="true" respawn_delay="1">
    <param name="camera" value="kinect4"/>
    <param name="scenario" value="$(arg scenario)"/>
    <param name="calibration_file" value="$(arg calibration_file)"/>
    <param name="build" value="$(arg build)"/>
    <param name="world" value="$(arg world)"/>
    <param name="kinematics_file" value="$(arg kinematics_file)"/>
  </node>
  <node name="etoh_fusion" pkg="hybrid_vs" type="etoh_fusion" respawn="true" respawn_delay="1">
    <param name="max_age" value="$(arg fusion_max_age)"/>
  </node>
</launch>
