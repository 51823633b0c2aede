"""The simulated side of the calibration's Cell (:class:`SimCell`), and its command line.

The procedure is ``hybrid_vs.calibration.procedure``; this module gives it the simulator as a
real cell would be used (frames, joint states, trajectories), and places the calibration targets
where an operator would.

    python -m hybrid_vs.sim.calibration_cell --output config/calibration.yaml --seed 7 --report
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import deque
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from hybrid_vs.arm.trajectory import Trajectory, default_tcp_speed_limit
from hybrid_vs.calibration.cell import CalibrationError, CellFrame
from hybrid_vs.calibration.io import CALIBRATION_FILE
from hybrid_vs.calibration.procedure import (
    REGISTRATIONS,
    STEREO_VIEWS,
    CalibrationParams,
    CalibrationResult,
    KinectCalibrationParams,
    StereoCalibrationParams,
    board_pose,
    calibrate,
    calibration_params,
    write_result,
)
from hybrid_vs.config import load_config
from hybrid_vs.sim.calibration_props import make_aprilgrid, make_marker
from hybrid_vs.sim.errors import WORLDS, with_world
from hybrid_vs.sim.simulation import JointStateSample, Simulation
from hybrid_vs.sim.stereo_model import StereoDisparityModel
from hybrid_vs.sim.world import quat_of


class SimCell:
    """The simulation as a real cell would be used: step it, collect frames and joint states."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.joint_states: deque[JointStateSample] = deque(maxlen=256)
        self.intrinsics = {c.name: c.intrinsics for c in sim.cameras}
        self.urdf = sim.urdf
        self.limits = sim.limits
        self.seed: Optional[int] = sim.seed

    @property
    def time(self) -> float:
        return self.sim.time

    def stereo_geometry(self) -> StereoDisparityModel:
        return self.sim.stereo_model()

    def step(self) -> list:
        out = self.sim.step()
        if out.joint_state is not None:
            self.joint_states.append(out.joint_state)
        return out.frames

    def frames_after(self, cameras: Sequence[str], since: float, count: int,
                     timeout_s: float) -> dict[str, list[CellFrame]]:
        """Step until each of ``cameras`` has delivered ``count`` frames captured after ``since``
        (s, simulated); CalibrationError after ``timeout_s`` of simulated time."""
        got: dict[str, list[CellFrame]] = {c: [] for c in cameras}
        deadline = self.sim.time + timeout_s
        while any(len(v) < count for v in got.values()):
            if self.sim.time > deadline:
                missing = [c for c, v in got.items() if len(v) < count]
                raise CalibrationError(f"no fresh frames from {missing} within {timeout_s} s")
            for f in self.step():
                if f.camera in got and f.capture_time > since + 1e-9 and len(got[f.camera]) < count:
                    got[f.camera].append(f)
        return got

    def joint_state_at(self, stamp: float) -> np.ndarray:
        """Arm joint positions (rad) of the latest joint state at or before ``stamp`` (s)."""
        names = list(self.sim.ur.joint_names)
        for js in reversed(self.joint_states):
            if js.stamp <= stamp + 1e-9:
                return np.array([js.positions[js.names.index(n)] for n in names])
        raise CalibrationError(f"no joint state at or before t = {stamp:.3f} s")

    def joint_positions(self) -> np.ndarray:
        return np.array(self.sim.controller.q, dtype=float)

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        return self.sim.tip_position(q)

    def command_trajectory(self, traj: Trajectory) -> None:
        self.sim.command_trajectory(traj)

    def wait_until_still(self, timeout_s: float) -> None:
        deadline = self.sim.time + timeout_s
        while self.sim.controller.busy:
            if self.sim.time > deadline:
                raise CalibrationError(f"the arm did not come to rest within {timeout_s} s")
            self.step()

    def jump_arm(self, q: np.ndarray) -> None:
        self.sim.teleport_arm(q)

    def has_target(self, name: str) -> bool:
        return name in self.sim.world.props

    def place_target(self, name: str, position_world: Sequence[float]) -> None:
        self.sim.world.place(name, np.asarray(position_world, dtype=float))

    def remove_target(self, name: str) -> None:
        self.sim.world.park(name)

    def hold_on_tip(self, name: str, offset_m: float) -> None:
        hold_on_tip(self.sim, name, offset_m)


def hold_on_tip(sim: Simulation, name: str, offset_m: float) -> None:
    """Place the target ``name`` as the operator holds it on the tool's tip: its centre
    ``offset_m`` (m) past the tip along the tool's axis (the tool as built: the simulator's own tip
    frame)."""
    world_T_tip = sim.world.link_pose("tip")
    sim.world.place(name, world_T_tip[:3, 3] + float(offset_m) * world_T_tip[:3, 2])


def prepare_cell(sim: Simulation, params: CalibrationParams) -> None:
    """Bring the calibration targets into the cell and clear it: the marker (kept in
    ``sim.world.props['marker']``, parked), the AprilGrid (``sim.world.props['aprilgrid']``) on
    the table at the board pose of ``params``, every other prop parked and the demonstrator
    stepped away (out of every view). Props of those names that the scenario already has are
    used as they are (an 'aprilgrid' must then be of ``params.grid``)."""
    world = sim.world
    if "marker" not in world.props:
        world.props["marker"] = make_marker(world.client, params.marker_radius_m)
    if "aprilgrid" not in world.props:
        world.props["aprilgrid"] = make_aprilgrid(world.client, params.grid)
    board = board_pose(params)
    world.place("aprilgrid", board[:3, 3], quat_of(board[:3, :3]))
    for name in world.props:
        if name != "aprilgrid":
            world.park(name)
    world.park_person()
    sim.target_hidden_until = math.inf   # the scenario's target stays out of the cell


def calibrate_sim(sim: Simulation, params: CalibrationParams = CalibrationParams(),
                  profile=None) -> CalibrationResult:
    """Prepare ``sim`` (built with ``render_workers=0``: the calibration targets exist only in
    its own world) and run the procedure on it."""
    if sim.pool is None or sim.pool.workers > 0:
        raise ValueError("calibrate: the Simulation must render inline (render_workers=0) with cameras enabled")
    prepare_cell(sim, params)
    return calibrate(SimCell(sim), params, profile)


def run(seed: Optional[int] = None, params: CalibrationParams = CalibrationParams(),
        world: Optional[str] = None) -> CalibrationResult:
    """Build the idle cell (seed: config/sim.yaml's unless given; ``world``: config/sim.yaml's
    unless given), calibrate, close."""
    sim = Simulation("idle", tcp_speed_limit=default_tcp_speed_limit(), seed=seed, render_workers=0,
                     sim_cfg=with_world(load_config("sim"), world))
    try:
        return calibrate_sim(sim, params)
    finally:
        sim.close()


def main(argv: Optional[Sequence[str]] = None, prog: str = "python -m hybrid_vs.sim.calibration_cell") -> int:
    """The CLI (scripts/calibrate): run the procedure in the simulator and write the calibration."""
    parser = argparse.ArgumentParser(prog=prog, description="Calibrate the Kinects' and the stereo sensor's "
                                     "extrinsics in the simulated cell (marker, AprilGrid, hand-eye).")
    parser.add_argument("--output", default=str(CALIBRATION_FILE),
                        help="calibration YAML to write (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=None, help="simulator seed (default: config/sim.yaml's)")
    parser.add_argument("--report", nargs="?", const="", default=None, metavar="FILE",
                        help="also write a JSON report of the residuals (default FILE: next to --output, .json)")
    parser.add_argument("--locations", type=int, default=KinectCalibrationParams.n_locations,
                        help="marker locations for the Kinects (default: %(default)s)")
    parser.add_argument("--poses", type=int, default=StereoCalibrationParams.n_poses,
                        help=f"arm poses for the stereo sensor (default: %(default)s, at most {len(STEREO_VIEWS)})")
    parser.add_argument("--frames-per-location", type=int, default=KinectCalibrationParams.frames_per_location,
                        help="Kinect frames averaged at each marker location (default: %(default)s)")
    parser.add_argument("--frames-per-pose", type=int, default=StereoCalibrationParams.frames_per_pose,
                        help="stereo frames averaged at each arm pose (default: %(default)s)")
    parser.add_argument("--pattern-seed", type=int, default=KinectCalibrationParams.pattern_seed,
                        help="seed of the marker location pattern (default: %(default)s)")
    parser.add_argument("--world", choices=WORLDS, default=None,
                        help="the simulated world to calibrate in (default: config/sim.yaml's)")
    parser.add_argument("--motion", choices=("trajectory", "jump"), default=CalibrationParams.motion,
                        help="how the arm moves: joint trajectories, or set at each pose (default: %(default)s)")
    parser.add_argument("--stereo-depth-scale", action=argparse.BooleanOptionalAction,
                        default=StereoCalibrationParams.use_depth_scale,
                        help="write the stereo mount fitted with a depth scale factor and that factor, which the "
                             "stereo tracker applies (default); --no-stereo-depth-scale writes the rigid mount")
    parser.add_argument("--kinect-fit", choices=REGISTRATIONS, default=KinectCalibrationParams.registration,
                        help="how the Kinects are registered: bundle (their poses and depth corrections in one fit "
                             "over every marker sighting, with the AprilGrid as the scale) or rigid (the paper's: "
                             "each onto the reference Kinect's centres) (default: %(default)s)")
    args = parser.parse_args(argv)
    if not 1 <= args.poses <= len(STEREO_VIEWS):
        parser.error(f"--poses must be in [1, {len(STEREO_VIEWS)}]")
    try:
        params = calibration_params(args.locations, args.poses, args.pattern_seed, args.motion,
                                    args.stereo_depth_scale, args.frames_per_location, args.frames_per_pose,
                                    args.kinect_fit)
    except ValueError as err:
        parser.error(str(err))
    try:
        result = run(args.seed, params, args.world)
    except CalibrationError as err:
        print(f"calibration failed: {err}", file=sys.stderr)
        return 1
    write_result(result, params, Path(args.output), args.report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
