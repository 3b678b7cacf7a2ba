# ROS parameters of the predictor node (placeholder: the node and its declared
# parameter schema come in a later issue). Loaded by launch/predictor.launch.py.
exo_motion_predictor:
  ros__parameters:
    urdf_path: build/human.urdf   # body model written by `exo-predict model`
