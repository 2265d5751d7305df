"""pedirl_ros: showing versus doing (Ho et al., NIPS 2016) as a numpy core and ROS 2 nodes."""

__version__ = "0.1.0"
