"""Replanner benchmark: wall time of one replanning segment (eq. 1, eq. 2, time parametrisation)
as the servo runs it, through the ball scenario's 22 waypoints in order, each from where the
previous one converged, with a kinematic arm that ends each segment at its goal; and of the
trajectory check that the bridge and the safety node run on every command
(``check_trajectory``), on those segments (per segment, and per 2 s of trajectory)."""
from __future__ import annotations

import time

import numpy as np

from hybrid_vs.arm.trajectory import ArmLimits, check_trajectory
from hybrid_vs.config import load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.experiments.servo import replanner_config
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.planning.replanner import SegmentPlanner
from hybrid_vs.urdf_chain import UrdfModel

MAX_SEGMENTS_PER_WAYPOINT = 30


def planner_figures(repeats: int = 3) -> dict:
    """{"planner_segment_ms_median", "planner_segment_ms_p90", "planner_segments",
    "planner_segments_per_waypoint_median", "trajectory_check_ms_median",
    "trajectory_check_ms_per_2s_median", "trajectory_check_tip_per_sample_ms_median"} over
    ``repeats`` passes of the 22 waypoints. The check maps its path samples to tips in one
    forward-kinematics pass, as the bridge and the safety node run it; the last figure is the same
    check with the tip computed per sample, for the ratio."""
    scenarios = load_config("scenarios")
    scenario = scenarios["scenarios"]["ball"]
    limits = ArmLimits.from_config(0.25)
    solver = IKSolver(UrdfModel.from_string(workcell_urdf(scenario["tool"])), "world", "tip")
    planner = SegmentPlanner(solver, limits, replanner_config(scenario["target"]))
    times_ms, per_waypoint, checks_ms, check_per_2s_ms, loop_ms = [], [], [], [], []

    def tip_of(q: np.ndarray) -> np.ndarray:
        return solver.fk(q)[:3, 3]

    def tips_of(qs: np.ndarray) -> np.ndarray:
        return solver.fk_batch(qs)[:, :3, 3]

    for _ in range(repeats):
        q = np.asarray(scenarios["defaults"]["home_q"], dtype=float)
        for ball in np.asarray(scenario["demonstrator"]["waypoints"], dtype=float):
            segments = 0
            for _ in range(MAX_SEGMENTS_PER_WAYPOINT):
                out = planner.plan(q, ball, 0.0)
                if out.status != "planned":
                    break
                times_ms.append(out.plan_ms)
                traj = out.segment.trajectory
                started = time.perf_counter()
                check_trajectory(traj, limits, tip_of, tips_of=tips_of)
                elapsed_ms = 1000.0 * (time.perf_counter() - started)
                checks_ms.append(elapsed_ms)
                started = time.perf_counter()
                check_trajectory(traj, limits, tip_of)
                loop_ms.append(1000.0 * (time.perf_counter() - started))
                if traj.duration > 0.0:
                    check_per_2s_ms.append(elapsed_ms * 2.0 / traj.duration)
                q = out.segment.q_goal
                segments += 1
            per_waypoint.append(segments)
    return {"planner_segment_ms_median": float(np.median(times_ms)),
            "planner_segment_ms_p90": float(np.percentile(times_ms, 90)),
            "planner_segments": len(times_ms),
            "planner_segments_per_waypoint_median": float(np.median(per_waypoint)),
            "trajectory_check_ms_median": float(np.median(checks_ms)),
            "trajectory_check_ms_per_2s_median": float(np.median(check_per_2s_ms)),
            "trajectory_check_tip_per_sample_ms_median": float(np.median(loop_ms))}


if __name__ == "__main__":
    import json
    print(json.dumps(planner_figures(), indent=2))
