# A trial's start, on /experiment/trial by experiment_runner (for the bag's replay):
# header.stamp is the instant the trial's servoing began, which the replay times it from (a
# bag's own receive time can come later on a loaded machine).
Header header
int32 trial    # from 0
