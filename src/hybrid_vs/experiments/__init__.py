"""Experiments: the paper's scenarios run in-process (``python -m hybrid_vs.experiments``) with
the same components as the ROS graph, deterministic for a seed."""
