# The paper's results (Cuevas-Velasquez et al., IROS 2018, Table I and the text), beside which
# the runners, the plots and `make demo` print ours. Times in s, errors in mm, rates 0-1.
ball:
  hybrid: {success_rate: 0.95, median_time_to_goal_s: 9.0, median_iterations: 11}
  kinect_only: {success_rate: 0.68, median_time_to_goal_s: 10.2, median_iterations: 12}
bullseye:
  hybrid: {median_error_mm: 15.0, median_time_to_goal_s: 6.4, median_iterations: 6}
  kinect_only: {median_error_mm: 25.0, median_time_to_goal_s: 5.8, median_iterations: 8}
straw:
  hybrid: {success_rate: 0.67, median_time_to_goal_s: 8.7, median_iterations: 6}
hand:
  hybrid: {success_rate: 0.75}
  kinect_only: {success_rate: 0.58}
tracking_etoh:
  hybrid: {median_error_mm: 38.0}
tracking_einh:
  hybrid: {median_error_mm: 18.0}
# no tracking figure for the corners: the registration error there, "up to 5 cm"
tracking_etoh_corners:
  hybrid: {median_error_mm: 50.0}
