<?xml version="1.0"?>
<!-- A catkin package around the `hnbf ros` command, only so that roslaunch can find the node:
     put examples/ros on ROS_PACKAGE_PATH (docs/ros.md), no build needed. -->
<package format="2">
  <name>hnbf_safety</name>
  <version>0.1.0</version>
  <description>The hnbf LIDAR safety filter (Alg. 2, Glotfelter et al., RA-L 2019) as a node between the planner and the robot.</description>
  <maintainer email="hnbf@example.invalid">hnbf developers</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
</package>
