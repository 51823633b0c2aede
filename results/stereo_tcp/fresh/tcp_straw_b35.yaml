# The straw tool's tip as the wrist stereo measures it on build 35, on the
# calibration build35-43b1e2bfa07e.yaml; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.
tool: straw
optical_p_tip_m:
- 0.014158130516422928
- 0.0013323353972783756
- 0.3183861945319161
tool0_p_tip_m:
- -0.0006024682172453971
- 0.001053682885006989
- 0.3014697837695898
design_tool0_p_tip_m:
- 0.0
- 0.0
- 0.3
frames: 12
spread_m: 0.0015076643201552573
