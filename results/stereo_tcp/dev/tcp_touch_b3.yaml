# The touch tool's tip as the wrist stereo measures it on build 3, on the
# calibration build3-f69a8b1c6547.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: touch
optical_p_tip_m:
- -0.001117705259015249
- 0.009643615275685396
- 0.2848274417191797
tool0_p_tip_m:
- -0.00010092964539037963
- 0.0007371180734477436
- 0.2588892182634567
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.26
frames: 12
spread_m: 0.0013360017227807678
