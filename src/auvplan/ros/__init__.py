"""The ROS 1 bridge: the mission adapter as a ROS node (thesis 2.3.1).

- auvplan.ros.messages: the JSON payloads of the node's topics, pure Python;
- auvplan.ros.node: the node (rospy is imported only when it runs);
- auvplan.ros.cli: the `auvplan ros-adapter` command.

Importing this package does not import rospy. The reference is docs/ros.md.
"""
