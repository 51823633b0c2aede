# The straw tool's tip as the wrist stereo measures it on build 1, on the
# calibration build1-2c5744168358.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- 0.0109002543949238
- -0.01446358385018372
- 0.32346699394153205
tool0_p_tip_m:
- -0.0016054272950896675
- -0.0026431886851308955
- 0.2969345371338264
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.0015314059202177713
