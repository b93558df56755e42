"""tether_msgs_bridge: the edge between the tether_sim physics core and ROS 2."""

__version__ = '0.1.0'
