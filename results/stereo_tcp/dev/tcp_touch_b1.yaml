# The touch tool's tip as the wrist stereo measures it on build 1, on the
# calibration build1-2c5744168358.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: touch
optical_p_tip_m:
- 0.009823896220419829
- -0.003895642878374555
- 0.2852491287598614
tool0_p_tip_m:
- -0.0011983677841735374
- -0.0026944975952995997
- 0.2572699835336895
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.26
frames: 12
spread_m: 0.001421009860759187
