#!/usr/bin/env python3
"""rostest (tests/namespace.test): the workcell runs under the namespace /cell1. Its topics,
clock and tf are there, none of them at the root, and the experiment ends with every trial
scored."""
import json
import time
import unittest
from pathlib import Path

import rosgraph
import rospy
import rostest

NS = "/cell1"
TOPICS = ("joint_states", "clock", "tf", "tf_static", "master/selection", "einh/estimate", "etoh/target",
          "kinect1/sd/image_color_rect", "stereo/disparity", "scaled_pos_joint_traj_controller/command")


class NamespaceTest(unittest.TestCase):
    def test_the_cell_runs_in_its_namespace(self):
        rospy.init_node("namespace_test")
        self.assertEqual(rospy.get_namespace(), NS + "/")
        out = Path(rospy.get_param("~results_dir"))
        deadline = time.monotonic() + rospy.get_param("~wall_timeout")
        started = time.time()
        master = rosgraph.Master("/namespace_test")
        published = set()
        while time.monotonic() < deadline and not rospy.is_shutdown():
            published = {name for name, _type in master.getPublishedTopics("")}
            if all(f"{NS}/{t}" in published for t in TOPICS):
                break
            time.sleep(0.5)
        missing = [t for t in TOPICS if f"{NS}/{t}" not in published]
        self.assertFalse(missing, f"not published under {NS}: {missing}")
        at_root = [t for t in TOPICS if f"/{t}" in published]
        self.assertFalse(at_root, f"published at the root: {at_root}")
        services = {s for s, _providers in master.getSystemState()[2]}
        self.assertIn(f"{NS}/replanner/enable", services)
        summary = out / "summary.json"
        while not (summary.exists() and summary.stat().st_mtime >= started) and time.monotonic() < deadline:
            time.sleep(0.5)
        self.assertTrue(summary.exists() and summary.stat().st_mtime >= started, f"no new {summary}")
        data = json.loads(summary.read_text())
        self.assertEqual((data["runner"], data["trials"]), ("ros", 2))
        self.assertGreater(data["success_rate"], 0.0, data)


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "namespace_test", NamespaceTest)
