<!--
  The hnbf safety filter between a planner and a TurtleBot3 (ROS 1), docs/ros.md.

  The TurtleBot3 bringup publishes /scan (LDS-01) and /odom and drives the base from /cmd_vel.
  The planner (move_base, a teleop, your controller) must publish on /cmd_vel_nominal instead:
  remap its output, e.g. <remap from="cmd_vel" to="cmd_vel_nominal"/> in its <node>, or
  include your planner's launch file below with that remap. hnbf then publishes the filtered
  /cmd_vel, and /hnbf/safety_status (diagnostic_msgs/DiagnosticArray) says what it did.

      export ROS_PACKAGE_PATH=/path/to/hnbf/examples/ros:$ROS_PACKAGE_PATH
      export HNBF=/path/to/hnbf/.venv/bin/hnbf     # if hnbf is not on PATH
      roslaunch turtlebot3_bringup turtlebot3_robot.launch      # on the robot
      roslaunch hnbf_safety turtlebot3_safety.launch model:=burger

  The defaults are the paper's (Sec. V: l = 0.05 m, d = 0.2 m, gamma = 100, eps = 0.2) and the
  platform limits and LIDAR mount of the chosen model (turtlebot3_description URDFs).
-->
<launch>
  <arg name="model" default="burger" doc="TurtleBot3 model: burger or waffle / waffle_pi"/>
  <arg name="planner_cmd" default="/cmd_vel_nominal" doc="where the planner publishes"/>
  <arg name="on_blind" default="stop" doc="stop, raise or ignore"/>
  <arg name="rate" default="50" doc="control rate with odometry [Hz]"/>

  <!-- Burger: 0.22 m/s, 2.84 rad/s, base_scan 0.032 m behind the wheel axis;
       Waffle (Pi): 0.26 m/s, 1.82 rad/s, base_scan 0.064 m behind it. -->
  <arg if="$(eval model == 'burger')" name="max_linear" default="0.22"/>
  <arg if="$(eval model == 'burger')" name="max_angular" default="2.84"/>
  <arg if="$(eval model == 'burger')" name="scan_x" default="-0.032"/>
  <arg unless="$(eval model == 'burger')" name="max_linear" default="0.26"/>
  <arg unless="$(eval model == 'burger')" name="max_angular" default="1.82"/>
  <arg unless="$(eval model == 'burger')" name="scan_x" default="-0.064"/>

  <node pkg="hnbf_safety" type="hnbf_node" name="hnbf_safety_filter" output="screen" required="true">
    <remap from="scan" to="/scan"/>
    <remap from="odom" to="/odom"/>
    <remap from="cmd_vel_nominal" to="$(arg planner_cmd)"/>
    <remap from="cmd_vel" to="/cmd_vel"/>
    <remap from="safety_status" to="/hnbf/safety_status"/>

    <param name="nid_offset" value="0.05"/>
    <param name="safe_distance" value="0.2"/>
    <param name="gamma" value="100.0"/>
    <param name="eps" value="0.2"/>
    <param name="max_linear" value="$(arg max_linear)"/>
    <param name="max_angular" value="$(arg max_angular)"/>
    <param name="max_scan_age" value="0.5"/>       <!-- 2.5 periods of the 5 Hz LDS-01 -->
    <param name="max_command_age" value="0.5"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="on_blind" value="$(arg on_blind)"/>
    <rosparam param="sensor_pose" subst_value="true">[$(arg scan_x), 0.0, 0.0]</rosparam>
  </node>
</launch>
