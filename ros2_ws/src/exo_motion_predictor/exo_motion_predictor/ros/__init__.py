"""ROS 2 adapters of the predictor: message conversions, the lift_planner and exo_controller nodes,
the suite launcher and the demo client. Everything here may import rclpy and exo_msgs; the
predictor core (the parent package) does not."""
