# The straw tool's tip as the wrist stereo measures it on build 3, on the
# calibration build3-f69a8b1c6547.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- -0.0018211406255323418
- 0.0004203535364547782
- 0.32372624389206256
tool0_p_tip_m:
- 0.0002318901780365007
- 0.001161569055429832
- 0.2988690789590535
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.0002735214324258942
