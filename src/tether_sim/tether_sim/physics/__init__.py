"""ROS-free physics core: bushing-chain tether, bridle, balloon, wind, implicit integrator.

Nothing in this package imports rclpy, ROS message packages, rerun or mcap (an
import-linter contract in pyproject.toml enforces it).
"""
