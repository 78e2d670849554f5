"""
Numerical core: model, controllers, references, disturbances, simulation, metrics.

Nothing in this package imports rclpy; it is plain NumPy (and Pinocchio for an arm
from its URDF, ``urdf_model``), deterministic given its inputs and a seed, and time
always arrives as an argument.
"""
