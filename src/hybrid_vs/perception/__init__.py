"""Target perception: Lab colour segmentation, 3D points from depth or disparity, the Kinect and
stereo trackers' cores, EtoH fusion and calibration. No ROS here."""
