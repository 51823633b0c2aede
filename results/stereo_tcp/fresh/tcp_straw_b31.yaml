# The straw tool's tip as the wrist stereo measures it on build 31, on the
# calibration build31-11c8e520b8d0.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- 0.007945377598618582
- -0.004509357245856358
- 0.32497406792462014
tool0_p_tip_m:
- 0.000148769472262264
- 0.0015815708203790703
- 0.29916055538246744
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.001438687284478431
