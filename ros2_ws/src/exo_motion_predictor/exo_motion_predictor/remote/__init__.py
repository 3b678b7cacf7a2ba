"""Remote access to the planner over Zenoh, without ROS on the client's side.

* ``protocol``: key expressions, the JSON schemas of tasks, replies, feedback and errors,
  request validation, and the Zenoh configurations of the bridge and of clients.
* ``client``: ``RemotePlanner``, the Python client (pure eclipse-zenoh).
* ``cli``: the ``exo-remote`` command (``plan``, ``watch``, ``list``, ``schema``).

The bridge itself (``exo_motion_predictor.ros.zenoh_bridge_node``) is a ROS node; this package
imports neither rclpy nor any ROS message package.
"""
