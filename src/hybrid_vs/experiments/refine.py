"""The online refinement's learning phase, in-process: hybrid servoing on the moving ball.

``learn_refinement`` runs the ``follow`` scenario's paths (the demonstrator carries the ball;
the servo follows it with the hybrid controller, in EinH nearly all the time) for a given span
of simulated time, with a
:class:`~hybrid_vs.calibration.online.KinectRefiner` on the servo loop, and returns the refined
calibration. ``python -m hybrid_vs.experiments --scenario tracking_etoh --refine`` measures the
tracking before and after it.
"""
from __future__ import annotations

from typing import Optional

from hybrid_vs.arm.trajectory import default_tcp_speed_limit
from hybrid_vs.calibration.io import Calibration
from hybrid_vs.calibration.online import KinectRefiner, RefinerParams
from hybrid_vs.description import KINECT_NAMES
from hybrid_vs.experiments.follow import run_one_path
from hybrid_vs.experiments.pipeline import PerceptionPipeline
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.sim.simulation import Simulation

LEARN_S = 180.0          # 3 simulated minutes of servoing
LEARN_SPEED_MPS = 0.05   # the follow scenario's slowest speed, under the refiner's max_speed_mps
# the velocity servo for the final approach: the segmented one stops before each plan and loses
# the moving ball from the stereo's view (EinH under 15 % of the time at 10 cm/s, the README's
# "Continuous servoing"); the hybrid controller keeps it in view
LEARN_CONTROLLER = "hybrid"


def kinect_frames() -> dict[str, str]:
    """Each Kinect's calibrated frame (its child frame in world)."""
    return {k: f"{k}_ir_optical_frame" for k in KINECT_NAMES}


def learn_refinement(sim_cfg: dict, seed: int, calibration: Calibration, seconds: Optional[float] = None,
                     params: Optional[RefinerParams] = None, workers: Optional[int] = 0,
                     speed_mps: float = LEARN_SPEED_MPS) -> tuple[Calibration, KinectRefiner, float]:
    """Servo on the moving ball for ``seconds`` of simulated time (None: LEARN_S) (the follow paths at
    ``speed_mps``, one after the other, with the hybrid controller) while the refiner learns. Returns (the refined
    calibration, the refiner, the scored seconds spent in EinH)."""
    params = params or RefinerParams.from_config()
    seconds = LEARN_S if seconds is None else seconds
    sim = Simulation("follow", default_tcp_speed_limit(), seed=seed, sim_cfg=sim_cfg, render_workers=workers)
    try:
        pipeline = PerceptionPipeline(sim, calibration)
        refiner = KinectRefiner(pipeline.world_T_kinect, params)
        loop = ServoLoop(sim, "hybrid", pipeline=pipeline, refiner=refiner, controller=LEARN_CONTROLLER)
        scen = sim.scenario
        end = sim.time + seconds
        einh_s = 0.0
        while sim.time < end - 1e-9:
            for name in scen["paths"]:
                left = end - sim.time
                if left <= 0.0:
                    break
                run = run_one_path(loop, name, speed_mps, min(float(scen["duration_s"]), left))
                einh_s += run.einh_fraction * min(float(scen["duration_s"]), left)
        return refiner.refined(calibration, kinect_frames()), refiner, einh_s
    finally:
        sim.close()
