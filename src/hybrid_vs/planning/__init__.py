"""The segmented replanner: eq. 1 (the goal), eq. 2 (the goal IK), the timing and the scheduler."""
