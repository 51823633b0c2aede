# The straw tool's tip as the wrist stereo measures it on build 33, on the
# calibration build33-748a2b11d01e.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- -0.0002875655861959418
- -0.002428480059081972
- 0.33483738243864547
tool0_p_tip_m:
- 4.520291247936403e-06
- -0.0001877608110565981
- 0.3008819262684717
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.001399779234234823
