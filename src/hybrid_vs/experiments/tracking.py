"""The paper's "Tracking Accuracy" experiments, in-process.

- tracking_etoh: the red ball fixed to the tool tip moves along the scenario's path at about
  10 cm/s; every fused EtoH estimate is scored against the ball's true position at the
  estimate's stamp. A trial is one leg of the path.
- tracking_einh: the bulls-eye is static; the arm places the stereo sensor in front of it from
  the scenario's viewpoints (within 45 deg and 0.20-0.40 m); every EinH estimate during the hold
  is scored against the bulls-eye's true centre. A trial is one viewpoint.
- tracking_etoh_corners: the demonstrator holds the ball still near each corner of the table,
  low and high; every fused EtoH estimate during a hold (after ``settle`` s) is scored against
  the ball's true position. A trial is one hold. The paper gives no figure for it; its
  registration error reaches 5 cm there, which is the threshold.

A trial succeeds when its median error is within the paper's figure for that sensor (38 mm
EtoH, 18 mm EinH); summary.json's median_error_mm is over every estimate of every trial.
"""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from hybrid_vs.arm.trajectory import Trajectory, rest_to_rest
from hybrid_vs.calibration.io import Calibration, load_calibration, shipped_calibration_file
from hybrid_vs.config import load_config
from hybrid_vs.experiments.pipeline import PerceptionPipeline, TimeSeries
from hybrid_vs.experiments.results import TrialResult
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.transforms import invert, look_at_rotation, make_transform, rot_y, rot_z

PAPER_MEDIAN_MM = {name: float(load_config("paper")[name]["hybrid"]["median_error_mm"])
                   for name in ("tracking_etoh", "tracking_einh", "tracking_etoh_corners")}
SETTLE_S = 1.0          # let the trackers and fusion see the target before a trial starts
MOVE_SPEED_FRACTION = 0.8  # moves between trials peak at this fraction of the limits


def _run(sim: Simulation, pipe: PerceptionPipeline, truth: TimeSeries, seconds: float,
         on_estimate: Callable, until: Optional[Callable[[], bool]] = None) -> None:
    end = sim.time + seconds
    while sim.time < end - 1e-9:
        out = sim.step()
        if out.truth is not None:
            truth.add(out.truth.stamp, out.truth.world_T_target[:3, 3])
        for est in pipe.feed(out):
            on_estimate(est)
        if until is not None and until():
            return


def _move(sim: Simulation, q_goal: np.ndarray, speed_mps: float, tip_of) -> float:
    """Command a smooth rest-to-rest joint move whose tip speed stays under ``speed_mps`` and
    within MOVE_SPEED_FRACTION of every limit; returns its duration (s)."""
    traj = rest_to_rest(sim.controller.q, q_goal, sim.limits, tip_of, MOVE_SPEED_FRACTION, speed_mps)
    sim.command_trajectory(traj)
    return traj.duration


def _move_line(sim: Simulation, tip: IKSolver, orientation: np.ndarray, start: np.ndarray, end: np.ndarray,
               speed_mps: float, step_m: float = 0.02) -> Optional[float]:
    """Command the tip along the straight line start -> end at ``speed_mps`` (IK every ``step_m``,
    linear in joint space between); returns the duration (s), None when a point has no IK."""
    n = max(1, int(np.ceil(np.linalg.norm(end - start) / step_m)))
    q = sim.controller.q.copy()
    qs, times = [], []
    for k in range(1, n + 1):
        point = start + (end - start) * k / n
        q = tip.solve(make_transform(orientation, point), q)
        if q is None:
            return None
        qs.append(q)
        times.append(np.linalg.norm(point - start) / speed_mps)
    sim.command_trajectory(Trajectory(np.asarray(times), np.asarray(qs)))
    return float(times[-1])


def run_tracking(sim: Simulation, trials: int, progress=None,
                 calibration: Optional[Calibration] = None) -> list[TrialResult]:
    """Run ``trials`` tracking trials of sim's scenario; returns their results. ``progress``
    (if given) is called with the results so far after each trial. ``calibration``: the
    sensors' extrinsics (default config/calibration.yaml)."""
    name = sim.scenario_name
    if calibration is None:
        calibration = load_calibration(shipped_calibration_file(sim.sim_cfg.get("world")))
    pipe = PerceptionPipeline(sim, calibration)
    truth = TimeSeries()
    tip = sim.model_solver("tip")
    tool0 = sim.model_solver("tool0")
    source = "einh" if name == "tracking_einh" else "etoh"
    threshold = PAPER_MEDIAN_MM[name]
    results: list[TrialResult] = []
    current: dict = {"samples": [], "active": False}

    def on_estimate(est) -> None:
        if est.source != source or not current["active"]:
            return
        true = truth.at(est.stamp)
        if true is not None:
            current["samples"].append(1000.0 * float(np.linalg.norm(est.position_world - true)))

    _run(sim, pipe, truth, SETTLE_S, on_estimate)
    if name == "tracking_etoh_corners":
        settle = float(sim.scenario["settle"])
        for k in range(trials):
            start, end = sim.demonstrator.pause_window(k)
            _run(sim, pipe, truth, max(0.0, start + settle - sim.time), on_estimate)
            current.update(samples=[], active=True)
            _run(sim, pipe, truth, max(0.0, end - sim.time), on_estimate)
            current["active"] = False
            results.append(_trial(k, current["samples"], threshold))
            if progress:
                progress(results)
    elif name == "tracking_etoh":
        waypoints = np.asarray(sim.scenario["path"]["waypoints"], dtype=float)
        speed = float(sim.scenario["path"]["speed"])
        orientation = tip.fk(sim.controller.q)[:3, :3]
        legs = [(waypoints[i], waypoints[i + 1]) for i in range(len(waypoints) - 1)]
        goal = make_transform(orientation, waypoints[0])
        q = tip.solve(goal, sim.controller.q)
        _run(sim, pipe, truth, _move(sim, q, 0.2, lambda qq: tip.fk(qq)[:3, 3]) + 0.5, on_estimate)
        for k in range(trials):
            a, b = legs[k % len(legs)]
            current.update(samples=[], active=True)
            duration = _move_line(sim, tip, orientation, tip.fk(sim.controller.q)[:3, 3], b, speed)
            if duration is None:
                results.append(TrialResult(k, False, note=f"no IK on the line to {b.tolist()}"))
                if progress:
                    progress(results)
                continue
            _run(sim, pipe, truth, duration + 0.2, on_estimate)
            results.append(_trial(k, current["samples"], threshold))
            current["active"] = False
            if progress:
                progress(results)
    else:
        world_T_target = sim.fixed_target_pose
        nominal = calibration.frame("stereo_optical_frame").parent_T_child
        viewpoints = sim.scenario["viewpoints"]
        hold = float(sim.scenario["hold"])
        for k in range(trials):
            dist, az, el = viewpoints[k % len(viewpoints)]
            world_T_optical = viewpoint_pose(world_T_target, dist, az, el)
            q_goal = tool0.solve(world_T_optical @ invert(nominal), sim.controller.q)
            if q_goal is None:
                results.append(TrialResult(k, False, note=f"no IK for viewpoint {k}"))
                if progress:
                    progress(results)
                continue
            _run(sim, pipe, truth, _move(sim, q_goal, 0.2, lambda qq: tip.fk(qq)[:3, 3]) + 0.3, on_estimate)
            current.update(samples=[], active=True)
            _run(sim, pipe, truth, hold, on_estimate)
            current["active"] = False
            results.append(_trial(k, current["samples"], threshold))
            if progress:
                progress(results)
    return results


def viewpoint_pose(world_T_target: np.ndarray, distance_m: float, azimuth_rad: float,
                   elevation_rad: float) -> np.ndarray:
    """world_T_optical of a camera ``distance_m`` from the target along its optical axis, seen
    from ``azimuth``/``elevation`` off the target's normal (the target body's +x)."""
    direction_target = rot_z(azimuth_rad) @ rot_y(-elevation_rad) @ np.array([1.0, 0.0, 0.0])
    direction = world_T_target[:3, :3] @ direction_target
    position = world_T_target[:3, 3] + distance_m * direction
    z_axis = -direction
    rot = look_at_rotation(z_axis, up=np.array([0.0, 0.0, 1.0]))  # x = optical z
    # optical frame: z forward, x right, y down
    optical = np.column_stack([-rot[:, 1], -rot[:, 2], rot[:, 0]])
    return make_transform(optical, position)


def _trial(k: int, samples: list, threshold_mm: float) -> TrialResult:
    if not samples:
        return TrialResult(k, False, detections=0, note="no estimate")
    median = float(np.median(samples))
    return TrialResult(k, median <= threshold_mm, error_mm=median, detections=len(samples),
                       error_samples_mm=list(samples))


def is_tracking(scenario: str) -> bool:
    return scenario in PAPER_MEDIAN_MM
