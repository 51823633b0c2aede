"""Recompute an experiment's results from its bag (``record:=true``), with the pure-Python
``rosbags`` library and no ROS master:

    python -m hybrid_vs.analysis BAG --out DIR [--kinematics-file FILE]

writes DIR/summary.json, DIR/trials.csv and the plots, as the runners do. The trials are
replayed with the runner's own rules (hybrid_vs.experiments.servoing.TrialMonitor) from what
the bag holds: /experiment/info (scenario, mode, seed, trials) and /experiment/trial (each
trial's start), /joint_states (the tip the servo knows, by forward kinematics), /sim/goal_truth and
/sim/tip_truth (scored), /master/target, /master/target_lost, /master/mode, the segments sent
(/scaled_pos_joint_traj_controller/command), /sim/demonstrator/arrived and the stage's verdicts
(the sim/trial action's goals and results). Times are the bag's (sim time). The tip the servo
knows is placed on the nominal kinematics, or with ``--kinematics-file`` on the arm's factory
calibration that the run was given (``kinematics_file:=``), as its tf placed it.
"""
from __future__ import annotations

import argparse
import bisect
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.experiments.report import figures_table, plot_bars, plot_distances, plot_paths
from hybrid_vs.experiments.results import summarise, write_summary, write_trials
from hybrid_vs.experiments.servo import replanner_config
from hybrid_vs.experiments.servoing import TrialMonitor, TrialRules
from hybrid_vs.experiments.trials import with_outcome
from hybrid_vs.factory_kinematics import apply_factory_kinematics, kinematics_label, load_factory_kinematics
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.master import ETOH
from hybrid_vs.planning.replanner import goal_axis
from hybrid_vs.sim.staging import stage_class
from hybrid_vs.urdf_chain import UrdfModel

GOALS = "/scaled_pos_joint_traj_controller/follow_joint_trajectory/goal"   # the segments sent as action goals
TOPICS = ("/experiment/info", "/experiment/trial", "/joint_states", "/sim/goal_truth", "/sim/tip_truth",
          "/master/target", "/master/target_lost", "/master/mode", "/scaled_pos_joint_traj_controller/command", GOALS,
          "/sim/demonstrator/arrived", "/sim/trial/goal", "/sim/trial/result")
SAMPLE_RATE_HZ = 50.0  # as experiment_runner


class BagError(ValueError):
    """The bag lacks what an experiment's replay needs."""


@dataclass
class Series:
    """Values over time (s), the latest at or before a time."""

    times: list = field(default_factory=list)
    values: list = field(default_factory=list)

    def add(self, t: float, value) -> None:
        self.times.append(t)
        self.values.append(value)

    def latest(self, t: float, default=None):
        i = bisect.bisect_right(self.times, t)
        return self.values[i - 1] if i else default

    def count(self, t: float) -> int:
        """How many values came at or before t."""
        return bisect.bisect_right(self.times, t)


def read_bag(path: Path) -> dict:
    """The experiment topics of a bag as Series (positions as arrays)."""
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    series = {topic: Series() for topic in TOPICS}
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic in TOPICS]
        for conn in connections:   # the package's own messages, from the definitions the bag holds
            if conn.msgtype not in store.types:   # and control_msgs', where the store lacks them
                store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        joint_names = None
        for conn, stamp_ns, raw in reader.messages(connections=connections):
            msg = store.deserialize_ros1(raw, conn.msgtype)
            t = stamp_ns * 1e-9
            topic = conn.topic
            if topic == "/joint_states":
                if joint_names is None:
                    joint_names = list(msg.name)
                value = np.asarray(msg.position, dtype=float)
            elif topic in ("/master/target", "/sim/demonstrator/arrived", "/sim/goal_truth", "/sim/tip_truth"):
                value = np.array([msg.point.x, msg.point.y, msg.point.z])
            elif topic == "/experiment/info":   # hybrid_vs/ExperimentInfo; std_msgs/String JSON in older bags
                value = (json.loads(msg.data) if hasattr(msg, "data") else
                         {"scenario": msg.scenario, "mode": msg.mode, "seed": int(msg.seed), "trials": int(msg.trials),
                          "build": int(msg.build)})
            elif topic == "/master/mode":
                value = msg.data
            elif topic == "/sim/trial/goal":     # the sim/trial action's goals: (goal id, trial, phase)
                value = (msg.goal_id.id, int(msg.goal.trial), int(msg.goal.phase))
            elif topic == "/sim/trial/result":   # ... and their results: (goal id, ok, why)
                value = (msg.status.goal_id.id, bool(msg.result.ok), str(msg.result.why))
            elif topic == "/master/target_lost":
                value = bool(msg.data)
            elif topic == "/experiment/trial":   # hybrid_vs/ExperimentTrial, timed by its stamp (the trial's start)
                if hasattr(msg, "header"):
                    t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                    value = int(msg.trial)
                else:   # std_msgs/Int32 in older bags: the bag's receive time
                    value = int(msg.data)
            else:
                value = 1
            series[topic].add(t, value)
    series["joint_names"] = joint_names
    return series


def tip_solver(tool: str, kinematics: Optional[Mapping[str, tuple]] = None) -> IKSolver:
    """FK from world to the tip of ``tool`` on the run's model of the arm: nominal, or with the
    factory calibration's joint origins ``kinematics`` (as Simulation.model_solver and tf have it)."""
    urdf = workcell_urdf(tool)
    if kinematics is not None:
        urdf = apply_factory_kinematics(urdf, kinematics)
    return IKSolver(UrdfModel.from_string(urdf), "world", "tip", calibrated=kinematics is not None)


def replay(series: dict, kinematics: Optional[Mapping[str, tuple]] = None) -> tuple[dict, list]:
    """The experiment's info and its trials' results, replayed from the bag's series;
    ``kinematics``: the factory calibration's joint origins the run's model had (None: nominal)."""
    if not series["/experiment/info"].values:
        raise BagError("no /experiment/info: was the bag recorded with experiment.launch record:=true?")
    info = series["/experiment/info"].values[-1]
    starts = series["/experiment/trial"]
    if not starts.times or not series["/joint_states"].times:
        raise BagError("no /experiment/trial or /joint_states in the bag")
    if not series["/sim/tip_truth"].times:
        raise BagError("no /sim/tip_truth in the bag (recorded before the bridge published it?): "
                       "the trials cannot be scored against the true tip")
    scenario = load_config("scenarios")["scenarios"][info["scenario"]]
    stage = stage_class(info["scenario"])
    finishes = {gid: trial for gid, trial, phase in series["/sim/trial/goal"].values if phase == 1}   # END
    outcomes = {finishes[gid]: (ok, why) for gid, ok, why in series["/sim/trial/result"].values if gid in finishes}
    config = replanner_config(scenario["target"])
    rules = TrialRules.of(scenario)
    solver = tip_solver(scenario["tool"], kinematics)
    order = [list(series["joint_names"]).index(n) for n in solver.joint_names]
    modes = series["/master/mode"]
    switch_times = [t for i, t in enumerate(modes.times) if i and modes.values[i] != modes.values[i - 1]]
    arrivals = series["/sim/demonstrator/arrived"]
    segments = Series(sorted(series["/scaled_pos_joint_traj_controller/command"].times + series[GOALS].times))
    results = []
    end_of_bag = max(series["/joint_states"].times[-1], starts.times[-1])
    for start, k in zip(starts.times, starts.values):  # a resumed run's first trial is not 0
        monitor = TrialMonitor(k, start, config.goal, lambda y, tg: goal_axis(config.goal, config.eq1, y, tg), rules,
                               segments.count(start), bisect.bisect_right(switch_times, start),
                               success_on_convergence=stage.success_on_convergence)
        arrivals0 = arrivals.count(start)
        first = start == starts.times[0]
        t, last = start, start
        while t < end_of_bag:
            t += 1.0 / SAMPLE_RATE_HZ
            q = series["/joint_states"].latest(t)
            truth = series["/sim/goal_truth"].latest(t)
            true_tip = series["/sim/tip_truth"].latest(t)
            if q is None or truth is None or true_tip is None:
                continue
            tip = solver.fk(q[order])[:3, 3]
            lost = series["/master/target_lost"].latest(t, False)
            estimate = series["/master/target"].latest(t)
            arrived = not stage.moving_target or (first and k == 0) or arrivals.count(t) > arrivals0
            done = monitor.update(t, t - last, tip, true_tip, truth, None if lost else estimate, modes.latest(t, ETOH),
                                  arrived, segments.count(t), bisect.bisect_right(switch_times, t))
            last = t
            if done:
                break
        if monitor.last is not None:
            results.append(with_outcome(monitor.result(), *outcomes.get(k, (True, ""))))
    return info, results


def analyse(bag: Path, out: Path, kinematics_file: Optional[Path] = None) -> dict:
    """Replay ``bag`` and write DIR's summary, trials and plots; returns the summary.
    ``kinematics_file``: the arm's factory calibration the run was given (ur_calibration's
    format; ConfigError if it does not read)."""
    wall0 = time.perf_counter()
    kinematics = load_factory_kinematics(kinematics_file) if kinematics_file is not None else None
    series = read_bag(bag)
    info, results = replay(series, kinematics)
    out.mkdir(parents=True, exist_ok=True)
    sim_span = series["/joint_states"].times[-1] - series["/joint_states"].times[0]
    rules = TrialRules.of(load_config("scenarios")["scenarios"][info["scenario"]])
    extra = {"source": str(bag), "kinematics": kinematics_label(kinematics is not None)}
    summary = summarise(info["scenario"], info["mode"], "ros", int(info["seed"]), results, sim_span,
                        time.perf_counter() - wall0, extra=extra, timeout_s=rules.timeout_s)
    write_trials(out / "trials.csv", results)
    write_summary(out / "summary.json", summary)
    histories = [r.history for r in results if r.history]
    if histories:
        tolerance = replanner_config(load_config("scenarios")["scenarios"][info["scenario"]]["target"]).goal.tolerance_m
        plot_distances(histories, out / "distance.png", tolerance)
        rests = np.asarray(series["/sim/demonstrator/arrived"].values or
                           load_config("scenarios")["scenarios"][info["scenario"]].get("locations", []),
                           dtype=float).reshape(-1, 3)
        plot_paths(rests, histories, out / "paths.png")
    plot_bars([summary], out / "paper.png")
    return summary


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.analysis", description=__doc__.splitlines()[0])
    parser.add_argument("bag", help="a bag recorded with experiment.launch record:=true")
    parser.add_argument("--out", required=True, help="results folder")
    parser.add_argument("--kinematics-file", metavar="FILE",
                        help="the arm's factory calibration the run was given (kinematics_file:=), so the tip the "
                             "servo knew is placed as its tf placed it (default: the nominal kinematics)")
    args = parser.parse_args(argv)
    bag = Path(args.bag)
    if not bag.is_file():
        parser.error(f"{bag}: no such file")
    try:
        summary = analyse(bag, Path(args.out), Path(args.kinematics_file) if args.kinematics_file else None)
    except (BagError, ConfigError) as err:
        parser.error(str(err))
    print(json.dumps(summary, indent=2))
    print(figures_table(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
