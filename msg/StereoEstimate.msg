# The stereo tracker's estimate of the target, with what the Master needs to switch on it.
# header.stamp: the disparity image's stamp; header.frame_id: world.
Header header
geometry_msgs/Point position_world      # m, in world
geometry_msgs/Point position_optical    # m, in the stereo's left optical frame
float64 frustum_distance_m              # signed distance inside the EinH frustum (m; < 0 outside)
