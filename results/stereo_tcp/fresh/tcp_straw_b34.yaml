# The straw tool's tip as the wrist stereo measures it on build 34, on the
# calibration build34-63fd34efa59c.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- -0.00542241241222582
- 0.0028990743431297015
- 0.3249099882620805
tool0_p_tip_m:
- -0.0017235602816064732
- -0.001561769460846563
- 0.3014776448640353
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.0013866259356469786
