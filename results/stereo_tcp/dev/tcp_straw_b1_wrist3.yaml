# The straw tool's tip as the wrist stereo measures it on build 1, on the
# calibration build1-2c5744168358.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- 0.010770511934997482
- -0.014451251056120926
- 0.3234892339094607
tool0_p_tip_m:
- -0.0015863410560540137
- -0.0025131851618797134
- 0.2969491870250324
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.00017041023096812236
