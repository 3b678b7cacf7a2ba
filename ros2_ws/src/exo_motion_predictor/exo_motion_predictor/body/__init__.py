"""The human body: the 55-DOF model, its kinematics and dynamics, passive joint moments, B-splines."""
