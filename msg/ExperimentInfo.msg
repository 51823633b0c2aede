# The experiment a run is, latched on /experiment/info by experiment_runner: what the bag's replay
# (hybrid_vs.analysis) needs to score it again.
string scenario    # config/scenarios.yaml: ball, bullseye, straw, hand
string mode        # hybrid | kinect_only
int32 seed         # the simulator's seed
int32 trials       # trials asked for
int32 build        # the cell as built (mount_error.seed); -1: the shipped build
