//! The simulator as a ROS 2 robot (written next).
