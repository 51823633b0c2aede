#!/usr/bin/env python3
"""rostest (tests/integration.test): a screenshot of rviz (rviz/workcell.rviz) under Xvfb shows
the robot and the markers, not an empty grid.

It waits until the Master and the replanner have published their markers and rviz has had
time to draw them, grabs the X display (xwd + ImageMagick), keeps the PNG in the test results
(``rviz_workcell.png``) and counts pixels by colour: the UR10's blue links, and the markers'
saturated colours that nothing in the ball scenario's scene has (the EinH frustum and target in
EinH green, the goal's magenta, the cyan lines from the cameras fusion uses).
"""
import colorsys
import os
import subprocess
import threading
import time
import unittest
from pathlib import Path

import numpy as np
import rospkg
import rospy
import rostest
from matplotlib.colors import rgb_to_hsv
from PIL import Image
from visualization_msgs.msg import MarkerArray

from hybrid_vs.ros import markers

WANTED_NS = {"master_target", "einh_frustum", "workcell_bounds", "status"}
DRAW_S = 8.0            # wall s for rviz to draw what it has received
ROBOT_RGB = (0.45, 0.6, 0.75)  # the UR10's ur_blue (hybrid_vs.description)
MIN_ROBOT_FRACTION = 0.002      # of the image
MIN_MARKER_FRACTION = 0.0005
MIN_DRAWN_FRACTION = 0.05       # pixels that are neither the background nor the grid


def results_dir() -> Path:
    base = os.environ.get("ROS_TEST_RESULTS_DIR") or rospkg.get_test_results_dir()
    path = Path(base) / "hybrid_vs"
    path.mkdir(parents=True, exist_ok=True)
    return path


def hue_sat_val(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W, 3) hue (deg), saturation, value (0-1)."""
    hsv = rgb_to_hsv(rgb / 255.0)
    hsv[..., 0] *= 360.0
    return hsv


def near_hue(hsv: np.ndarray, rgb: tuple, hue_tol_deg: float, sat_range: tuple) -> np.ndarray:
    """Pixels whose hue is within ``hue_tol_deg`` of ``rgb``'s and whose saturation is in
    ``sat_range`` (shading changes the value, not much the hue)."""
    hue = colorsys.rgb_to_hsv(*rgb[:3])[0] * 360.0
    dh = np.abs((hsv[..., 0] - hue + 180.0) % 360.0 - 180.0)
    return (dh < hue_tol_deg) & (hsv[..., 1] >= sat_range[0]) & (hsv[..., 1] <= sat_range[1]) & (hsv[..., 2] > 0.15)


class RvizScreenshotTest(unittest.TestCase):
    def test_the_screenshot_shows_the_robot_and_the_markers(self):
        rospy.init_node("rviz_screenshot_test")
        wall_timeout = float(rospy.get_param("~wall_timeout", 150.0))
        display = os.environ.get("DISPLAY")
        self.assertTrue(display, "no DISPLAY: run the suite under Xvfb (tests/run_ros_tests.sh does)")
        seen, lock = set(), threading.Lock()

        def on_markers(msg):
            with lock:
                seen.update(m.ns for m in msg.markers)

        rospy.Subscriber("/hybrid_vs/markers", MarkerArray, on_markers, queue_size=50)
        deadline = time.monotonic() + wall_timeout
        while time.monotonic() < deadline and not rospy.is_shutdown():
            with lock:
                if WANTED_NS <= seen:
                    break
            time.sleep(0.2)
        with lock:
            self.assertTrue(WANTED_NS <= seen, f"markers never published: {sorted(WANTED_NS - seen)}")
        time.sleep(DRAW_S)

        png = results_dir() / "rviz_workcell.png"
        grab = subprocess.run(f"xwd -root -silent -display {display} | convert xwd:- png:{png}", shell=True,
                              capture_output=True, text=True, timeout=60)
        self.assertEqual(grab.returncode, 0, f"xwd | convert failed: {grab.stderr}")
        rgb = np.asarray(Image.open(png).convert("RGB"))
        rospy.loginfo("rviz screenshot: %s (%dx%d)", png, rgb.shape[1], rgb.shape[0])
        step = 2  # every other pixel is plenty for the fractions
        hsv = hue_sat_val(np.ascontiguousarray(rgb[::step, ::step]))
        n = hsv.shape[0] * hsv.shape[1]
        grey = hsv[..., 1] < 0.08
        dark = hsv[..., 2] < 0.25
        drawn = float(np.mean(~(grey & dark)))
        robot = float(np.count_nonzero(near_hue(hsv, ROBOT_RGB, 12.0, (0.2, 0.55)))) / n
        marker_colours = ("einh", "goal", "cameras_used")  # colours that nothing in the scene has
        marker = float(np.count_nonzero(np.any([near_hue(hsv, markers.COLOURS[c], 10.0, (0.6, 1.0))
                                                for c in marker_colours], axis=0))) / n
        rospy.loginfo("rviz screenshot: drawn %.3f, robot %.4f, markers %.4f", drawn, robot, marker)
        self.assertGreater(drawn, MIN_DRAWN_FRACTION, f"{png}: the view is (nearly) empty")
        self.assertGreater(robot, MIN_ROBOT_FRACTION, f"{png}: no UR10 blue in the view")
        self.assertGreater(marker, MIN_MARKER_FRACTION, f"{png}: no marker colours in the view")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "rviz_screenshot_test", RvizScreenshotTest)
