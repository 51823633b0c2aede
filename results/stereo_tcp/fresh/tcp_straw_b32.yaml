# The straw tool's tip as the wrist stereo measures it on build 32, on the
# calibration build32-c7302ef21b0d.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- -0.002875524102742164
- -0.004822549146445813
- 0.3334935651228039
tool0_p_tip_m:
- 0.0013292078398424861
- -0.0006121908928693404
- 0.2996795808689486
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.0014039143056690925
