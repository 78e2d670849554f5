"""twolink_ros: ABSMC trajectory tracking of a two-link arm as a ROS 2 node graph."""
