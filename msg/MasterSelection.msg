# The Master's selection at one decision (published at its rate): the mode, the selected target
# and its source in one message, so that the replanner never pairs them by hand.
# header.stamp: the selected estimate's stamp (the decision's time when there is none);
# header.frame_id: world.
Header header
string mode                       # EtoH or EinH
bool has_target                   # false: no current estimate in this mode (the arm holds)
geometry_msgs/Point position      # the target in world (m); zero without a target
string source                     # etoh or einh; empty without a target
bool target_lost                  # no estimate for longer than the Master's no-target timeout
