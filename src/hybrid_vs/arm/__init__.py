"""The arm: its controller model (trajectory, limits, checks) and the safety gate."""
