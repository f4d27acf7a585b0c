"""Tests of hnbf.robots.ros and hnbf replay: the core without ROS, ROS 2 offline, ROS 1 live."""
