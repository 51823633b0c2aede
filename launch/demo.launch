<?xml version="1.0"?>
<!-- make demo: the simulated workcell servoing to the ball (hybrid mode), headless, watched by
     demo_monitor, which prints what ran and ends the launch. -->
<launch>
  <arg name="scenario" default="ball" doc="scenario to run (see workcell.launch)"/>
  <arg name="mode" default="hybrid" doc="hybrid | kinect_only"/>
  <arg name="duration" default="30.0" doc="sim seconds to watch"/>
  <arg name="real_time_factor" default="0.0" doc="simulated s per wall s (0: as fast as possible)"/>
  <include file="$(find hybrid_vs)/launch/workcell.launch">
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="mode" value="$(arg mode)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
  </include>
  <node name="demo_monitor" pkg="hybrid_vs" type="demo_monitor" output="screen" required="true">
    <param name="duration" value="$(arg duration)"/>
  </node>
</launch>
