"""The ROS 1 bridge: the mission adapter as a ROS node (thesis 2.3.1).

- auvplan.ros.messages: the JSON payloads of the node's topics, pure Python;
- auvplan.ros.config: the node's parameters and its pose frame (cells, or metres in ENU or
  NED), pure Python;
- auvplan.ros.core: the node's state and replanning (the executive's task objects and
  capability check), pure Python, ready for a ROS 2 wiring;
- auvplan.ros.wiring: the rospy topics and service around a core;
- auvplan.ros.lifecycle: start-up, signals, the main loop and exit codes;
- auvplan.ros.node: the public names of all of them, gathered;
- auvplan.ros.cli: the `auvplan ros-adapter` command.

Importing any of them imports no rospy (only lifecycle's run_node loads it). The reference
is docs/ros.md.
"""
