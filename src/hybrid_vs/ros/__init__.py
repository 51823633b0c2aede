"""rospy glue shared by the nodes in scripts/: parameters, diagnostics. The algorithms live in
the ROS-free modules of hybrid_vs."""
