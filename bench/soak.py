#!/usr/bin/env python3
"""Soak benchmark: the whole workcell (workcell.launch, ball scenario: the demonstrator carries
the ball through its 22 waypoints again and again) for --sim-minutes of simulated time. Every
--sample-s of sim time it records each node's resident memory (RSS, from /proc) and the message
rate of the main topics; at the end it prints one JSON object: per node the RSS at the first and
last sample, its peak, its median over each half of the run and its slope (MiB per simulated
minute, least squares over the second half), and per topic the rate in the first and the last
window, its median over each half and its range, so that growth shows. The --json file also
holds every sample.

    python bench/soak.py --sim-minutes 30 --json bench/soak.json
    python bench/soak.py --sim-minutes 1 --sample-s 10     # graph_rtf, as bench/run.py measures it

Run it alone: it starts its own roscore on --port. A benchmark, not a test.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
import xmlrpc.client
from pathlib import Path

import numpy as np

TOPICS = ["/joint_states", "/kinect1/target", "/etoh/target", "/einh/target", "/master/target",
          "/scaled_pos_joint_traj_controller/command", "/hybrid_vs/markers", "/diagnostics"]
CAMERAS = ["kinect1", "kinect2", "kinect3", "kinect4", "stereo"]
INFO_TOPICS = {c: (f"/{c}/sd/camera_info" if c != "stereo" else "/stereo/left/camera_info") for c in CAMERAS}
ROOT = Path(__file__).resolve().parents[1]


def rss_mib(pid: int) -> float:
    """Resident memory of a process and its children (render workers), MiB."""
    total = 0.0
    pids = [pid]
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
        pids += [int(c) for c in children]
    except OSError:
        pass
    for p in pids:
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) / 1024.0
        except OSError:
            continue
    return total


def node_pids(master) -> dict:
    import rosnode
    pids = {}
    for node in rosnode.get_node_names():
        if node.startswith("/soak"):
            continue
        uri = rosnode.get_api_uri(master, node, skip_cache=True)
        if not uri:
            continue
        try:
            code, _msg, pid = xmlrpc.client.ServerProxy(uri).getPid("/soak")
        except OSError:
            continue
        if code == 1:
            pids[node] = int(pid)
    return pids


def slope_per_minute(times_s, values) -> float:
    t, v = np.asarray(times_s, dtype=float), np.asarray(values, dtype=float)
    half = len(t) // 2
    if len(t) - half < 2:
        return 0.0
    return float(np.polyfit(t[half:] / 60.0, v[half:], 1)[0])


def halves_median(values) -> tuple:
    """The medians of the first and the second half of ``values``."""
    half = len(values) // 2
    return float(np.median(values[:max(half, 1)])), float(np.median(values[half:]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-minutes", type=float, default=30.0)
    parser.add_argument("--sample-s", type=float, default=30.0, help="sim s between samples")
    parser.add_argument("--port", type=int, default=11391)
    parser.add_argument("--json", help="also write the figures here")
    parser.add_argument("--wall-timeout", type=float, default=4 * 3600.0)
    parser.add_argument("--renderer", default="gl", choices=["gl", "tinyrenderer"], help="the cameras' renderer")
    parser.add_argument("--real-time-factor", type=float, default=0.0,
                        help="the bridge's real_time_factor (default 0: as fast as the graph can)")
    parser.add_argument("--lockstep", default="true", choices=["true", "false"],
                        help="the bridge's clock waits for the trackers (the launch arg lockstep)")
    parser.add_argument("--lockstep-processing", default="",
                        help="sim s a tracker has for a frame before the clock waits (default config/sim.yaml's)")
    args = parser.parse_args()
    if args.sim_minutes <= 0 or args.sample_s <= 0:
        parser.error("--sim-minutes and --sample-s must be positive")
    os.environ["ROS_MASTER_URI"] = f"http://localhost:{args.port}"
    launch = subprocess.Popen(["roslaunch", "-p", str(args.port), "hybrid_vs", "workcell.launch", "scenario:=ball",
                               f"real_time_factor:={args.real_time_factor}", f"renderer:={args.renderer}",
                               f"lockstep:={args.lockstep}", f"lockstep_processing:={args.lockstep_processing}"],
                              cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        return soak(args)
    finally:
        os.killpg(launch.pid, signal.SIGINT)
        try:
            launch.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)


def soak(args) -> int:
    import rosgraph
    import rospy
    wall0 = time.monotonic()
    while not rosgraph.is_master_online():
        if time.monotonic() - wall0 > 60:
            print("soak: no ROS master", file=sys.stderr)
            return 1
        time.sleep(0.5)
    rospy.init_node("soak", disable_signals=True)
    from diagnostic_msgs.msg import DiagnosticArray
    lock = threading.Lock()
    counts = {t: 0 for t in TOPICS + list(INFO_TOPICS.values())}
    taken = {}   # camera -> (frames its tracker took (diagnostics key "frames"), frames published then)

    def count(_msg, topic):
        with lock:
            counts[topic] += 1

    def on_diagnostics(msg):
        count(msg, "/diagnostics")
        for status in msg.status:
            name = status.name.split(":")[0].strip().lstrip("/")
            camera = name[:-len("_tracker")] if name.endswith("_tracker") else None
            values = {kv.key: kv.value for kv in status.values}
            if camera in INFO_TOPICS and "frames" in values:
                with lock:   # with the frames published so far: the pair is read at one instant
                    taken[camera] = (int(values["frames"]), counts[INFO_TOPICS[camera]])

    for topic in counts:   # /diagnostics is counted by on_diagnostics: one type per topic in a node
        if topic != "/diagnostics":
            rospy.Subscriber(topic, rospy.AnyMsg, count, callback_args=topic, queue_size=100)
    rospy.Subscriber("/diagnostics", DiagnosticArray, on_diagnostics, queue_size=50)
    while rospy.get_time() < 5.0:  # the graph is up and the sim runs
        if time.monotonic() - wall0 > 300:
            print("soak: the simulation did not start", file=sys.stderr)
            return 1
        time.sleep(0.5)
    master = rosgraph.Master("/soak")
    samples = []   # (sim s, {node: MiB}, {topic: Hz})
    pids = node_pids(master)
    end = args.sim_minutes * 60.0
    last_t, last_counts = rospy.get_time(), dict(counts)
    with lock:
        start_taken = dict(taken)
    start_sim, start_wall = last_t, time.monotonic()
    while rospy.get_time() < end and time.monotonic() - wall0 < args.wall_timeout:
        target = last_t + args.sample_s
        while rospy.get_time() < target and time.monotonic() - wall0 < args.wall_timeout:
            time.sleep(0.5)
        now = rospy.get_time()
        with lock:
            snapshot = dict(counts)
        rates = {t: (snapshot[t] - last_counts[t]) / max(now - last_t, 1e-9) for t in TOPICS}
        pids.update({n: p for n, p in node_pids(master).items() if n not in pids})
        samples.append((now, {n: rss_mib(p) for n, p in pids.items()}, rates))
        last_t, last_counts = now, snapshot
    if len(samples) < 2:
        print("soak: fewer than two samples", file=sys.stderr)
        return 1
    graph_rtf = (samples[-1][0] - start_sim) / max(time.monotonic() - start_wall, 1e-9)
    with lock:
        end_taken = dict(taken)
    dropped = {}
    for camera in INFO_TOPICS:
        took0, pub0 = start_taken.get(camera, (0, 0))
        took1, pub1 = end_taken.get(camera, (0, 0))
        published, took = pub1 - pub0, took1 - took0
        dropped[camera] = {"published": published, "taken": took,
                           "dropped_fraction": round(max(0.0, 1.0 - took / published), 4) if published else None}
    times = [s[0] for s in samples]
    nodes = {}
    for node in sorted(pids):
        series = [s[1].get(node, 0.0) for s in samples]
        first_half, second_half = halves_median(series)
        nodes[node] = {"rss_first_mib": round(series[0], 1), "rss_last_mib": round(series[-1], 1),
                       "rss_peak_mib": round(max(series), 1), "rss_median_first_half_mib": round(first_half, 1),
                       "rss_median_second_half_mib": round(second_half, 1),
                       "rss_slope_mib_per_sim_min": round(slope_per_minute(times, series), 3)}
    topics = {}
    for t in TOPICS:
        series = [s[2][t] for s in samples]
        first_half, second_half = halves_median(series)
        topics[t] = {"hz_first": round(series[0], 2), "hz_last": round(series[-1], 2),
                     "hz_median_first_half": round(first_half, 2), "hz_median_second_half": round(second_half, 2),
                     "hz_min": round(min(series), 2), "hz_max": round(max(series), 2)}
    figures = {"sim_minutes": round(times[-1] / 60.0, 2), "wall_minutes": round((time.monotonic() - wall0) / 60.0, 2),
               "graph_rtf": round(graph_rtf, 3), "real_time_factor": args.real_time_factor,
               "renderer": args.renderer, "dropped": dropped,
               "samples": len(samples), "sample_s": args.sample_s, "nodes": nodes, "topics": topics}
    text = json.dumps(figures, indent=2)
    print(text)
    if args.json:
        series = [{"sim_s": round(t, 1), "rss_mib": {n: round(v, 1) for n, v in rss.items()},
                   "hz": {k: round(v, 2) for k, v in hz.items()}} for t, rss, hz in samples]
        Path(args.json).write_text(json.dumps({**figures, "series": series}, indent=2) + "\n")
    rospy.signal_shutdown("soak done")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
