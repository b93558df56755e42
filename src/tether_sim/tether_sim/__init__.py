"""tether-sim: a tethered balloon on a bushing-chain tether, with ROS 2 telemetry."""

__version__ = '0.1.0'
