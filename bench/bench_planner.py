"""Replanner benchmark: wall time of one replanning segment (eq. 1, eq. 2, time parametrisation)
as the servo runs it, through the ball scenario's 22 waypoints in order, each from where the
previous one converged, with a kinematic arm that ends each segment at its goal."""
from __future__ import annotations

import numpy as np

from hybrid_vs.config import load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.experiments.servo import replanner_config
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.replanner import SegmentPlanner
from hybrid_vs.sim.arm_controller import ArmLimits
from hybrid_vs.urdf_chain import UrdfModel

MAX_SEGMENTS_PER_WAYPOINT = 30


def planner_figures(repeats: int = 3) -> dict:
    """{"planner_segment_ms_median", "planner_segment_ms_p90", "planner_segments",
    "planner_segments_per_waypoint_median"} over ``repeats`` passes of the 22 waypoints."""
    scenarios = load_config("scenarios")
    scenario = scenarios["scenarios"]["ball"]
    limits = ArmLimits.from_config(0.25)
    solver = IKSolver(UrdfModel.from_string(workcell_urdf(scenario["tool"])), "world", "tip")
    planner = SegmentPlanner(solver, limits, replanner_config(scenario["target"]))
    times_ms, per_waypoint = [], []
    for _ in range(repeats):
        q = np.asarray(scenarios["defaults"]["home_q"], dtype=float)
        for ball in np.asarray(scenario["demonstrator"]["waypoints"], dtype=float):
            segments = 0
            for _ in range(MAX_SEGMENTS_PER_WAYPOINT):
                out = planner.plan(q, ball, 0.0)
                if out.status != "planned":
                    break
                times_ms.append(out.plan_ms)
                q = out.segment.q_goal
                segments += 1
            per_waypoint.append(segments)
    return {"planner_segment_ms_median": float(np.median(times_ms)),
            "planner_segment_ms_p90": float(np.percentile(times_ms, 90)),
            "planner_segments": len(times_ms),
            "planner_segments_per_waypoint_median": float(np.median(per_waypoint))}


if __name__ == "__main__":
    import json
    print(json.dumps(planner_figures(), indent=2))
