"""Builds: one simulated cell as built, and its calibration.

A build is what ``mount_error.seed`` draws (config/sim.yaml): the sensors' mounts and their
systematic errors. Running on build N means calibrating build N first, with the same procedure a
user runs on a real cell (hybrid_vs.calibration.procedure), and servoing on that calibration. The
calibration is cached per build and per simulator configuration (a hash of both and of the
procedure's parameters), so it runs once:

    python -m hybrid_vs.experiments.builds --build 31        # calibrate build 31 (or find it cached)

The shipped build (config/sim.yaml's seed, 7) uses config/calibration.yaml. Builds 1-20 are for
development and tuning; results are reported on other builds, named next to them.
"""
from __future__ import annotations

import argparse
import copy
import fcntl
import hashlib
import json
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Optional, Sequence, TypeVar

from hybrid_vs.arm.trajectory import default_tcp_speed_limit
from hybrid_vs.calibration.io import Calibration, load_calibration, save_calibration, shipped_calibration_file
from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.sim.errors import with_world

if TYPE_CHECKING:
    from hybrid_vs.calibration.tcp import TcpResult

Calibrate = Callable[[dict], Calibration]   # sim config -> the calibration its cell gives


def shipped_build() -> int:
    """The build config/calibration.yaml belongs to (config/sim.yaml's mount_error.seed)."""
    return int(load_config("sim")["mount_error"]["seed"])


def build_sim_config(build: int, base: Optional[dict] = None) -> dict:
    """config/sim.yaml (or ``base``) with the cell built from ``build``."""
    if isinstance(build, bool) or not isinstance(build, int) or build < 0:
        raise ConfigError(f"build: expected a non-negative integer, got {build!r}")
    cfg = copy.deepcopy(dict(base if base is not None else load_config("sim")))
    cfg["mount_error"] = {**cfg["mount_error"], "seed": build}
    return cfg


def cache_dir() -> Path:
    """Where calibrations of builds are kept ($XDG_CACHE_HOME/hybrid_vs/calibration)."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "hybrid_vs" / "calibration"


def _procedure(registration: Optional[str] = None):
    """The procedure's parameters, with ``registration`` for the Kinects (None: its default)."""
    from hybrid_vs.calibration.procedure import calibration_params
    return calibration_params() if registration is None else calibration_params(registration=registration)


def _procedure_params(registration: Optional[str] = None) -> dict:
    return asdict(_procedure(registration))


def _targets_read(marker_profile: str) -> dict:
    """What of config/targets.yaml the procedure reads: the marker's (``marker_profile``) and the
    glossy targets' colour profiles, and the glossy targets' tracker parameters (the stereo's
    offset on them is measured with the tracker's own model)."""
    from hybrid_vs.calibration.procedure import GLOSSY_PROFILES
    targets = load_config("targets")
    names = (marker_profile, *GLOSSY_PROFILES)
    return {"profiles": {n: targets.get("profiles", {}).get(n) for n in names},
            "trackers": {n: targets.get("trackers", {}).get(n) for n in GLOSSY_PROFILES}}


def cache_key(sim_cfg: dict, params: Optional[dict] = None) -> str:
    """12 hex digits of the simulator configuration, the procedure's parameters and what of the
    targets' configuration it reads (the error sources' ``source`` notes left out: they say
    where a value comes from, not what it is; and ``lockstep``: how the bridge paces its clock,
    not the cell)."""
    cfg = dict(sim_cfg)
    cfg.pop("lockstep", None)
    if isinstance(cfg.get("errors"), dict):
        cfg["errors"] = {name: {k: v for k, v in spec.items() if k != "source"} if isinstance(spec, dict) else spec
                         for name, spec in cfg["errors"].items()}
    procedure = params if params is not None else _procedure_params()
    text = json.dumps({"sim": cfg, "procedure": procedure, "targets": _targets_read(procedure["profile"])},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def _calibrate_in_sim(sim_cfg: dict, registration: Optional[str] = None,
                      kinematics: Optional[Mapping] = None) -> Calibration:
    from hybrid_vs.sim.calibration_cell import calibrate_sim
    from hybrid_vs.sim.simulation import Simulation
    sim = Simulation("idle", tcp_speed_limit=default_tcp_speed_limit(), sim_cfg=sim_cfg, render_workers=0,
                     kinematics=kinematics)
    try:
        return calibrate_sim(sim, _procedure(registration)).calibration()
    finally:
        sim.close()


def calibration_for_build(build: int, sim_cfg: Optional[dict] = None, calibrate: Optional[Calibrate] = None,
                          directory: Optional[Path] = None, registration: Optional[str] = None,
                          kinematics: Optional[Mapping] = None) -> tuple[Calibration, Path]:
    """(the calibration of ``build``, the file it is in): config/calibration.yaml for the shipped
    build on the shipped configuration, else the cached one, calibrating (and caching) it first.
    ``registration``: how the Kinects are registered ('rigid', the paper's; 'bundle'; None: the
    procedure's default); any but the default calibrates the shipped build too. ``kinematics``:
    the arm's factory calibration that the planner's model uses (hybrid_vs.sim.simulation
    ``factory_kinematics``), which the hand-eye is measured on too (cached apart; None: the
    nominal model)."""
    cfg = build_sim_config(build, sim_cfg)
    world = str(cfg.get("world", "paper"))
    if (registration is None and kinematics is None and build == shipped_build()
            and cfg == build_sim_config(build, with_world(load_config("sim"), world))):
        shipped = shipped_calibration_file(world)
        return load_calibration(shipped), shipped
    if calibrate is None:
        def calibrate(c: dict) -> Calibration:
            return _calibrate_in_sim(c, registration, kinematics)
    params = _procedure_params(registration)
    if kinematics is not None:
        params = {**params, "factory_kinematics": {k: list(v) for k, v in sorted(kinematics.items())}}
    key = cache_key(cfg) if registration is None and kinematics is None else cache_key(cfg, params)
    path = (directory or cache_dir()) / f"build{build}-{key}.yaml"
    header = (f"# Calibration of build {build} (mount_error.seed), measured in the simulated cell\n"
              "# by hybrid_vs.calibration.procedure; cached by hybrid_vs.experiments.builds.\n")
    return _cached(path, lambda: calibrate(cfg), lambda c, p: save_calibration(c, p, header=header),
                   load_calibration), path


_T = TypeVar("_T")


def _cached(path: Path, make: Callable[[], _T], save: Callable[[_T, Path], None],
            load: Callable[[Path], _T]) -> _T:
    """``load(path)``, after ``save(make(), path)`` if ``path`` does not exist yet. One process
    makes a file; others that want it meanwhile wait on ``path``'s lock for it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "w", encoding="utf-8") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.exists():
            save(make(), path)
    return load(path)


def _tcp_in_sim(sim_cfg: dict, tool: str, calibration: Calibration,
                kinematics: Optional[Mapping] = None) -> "TcpResult":
    from hybrid_vs.calibration.tcp import TcpParams, measure_tcp
    from hybrid_vs.perception.segmentation import load_profiles
    from hybrid_vs.sim.calibration_cell import SimCell, prepare_cell
    from hybrid_vs.sim.simulation import Simulation
    params = _procedure()
    sim = Simulation("idle", tcp_speed_limit=default_tcp_speed_limit(), sim_cfg=sim_cfg, render_workers=0,
                     kinematics=kinematics, tool=tool)
    try:
        prepare_cell(sim, params)
        return measure_tcp(SimCell(sim), tool, calibration, load_profiles()[params.profile], params.marker_radius_m,
                           TcpParams(), params)
    finally:
        sim.close()


def tcp_for_build(build: int, tool: str, sim_cfg: Optional[dict] = None, directory: Optional[Path] = None,
                  kinematics: Optional[Mapping] = None) -> tuple["TcpResult", Path]:
    """(``tool``'s tip as the wrist stereo measures it on ``build``, the file it is in): the
    TCP step (hybrid_vs.calibration.tcp) on the build's calibration (:func:`calibration_for_build`,
    the arm's model ``kinematics`` as there), cached per build, tool and configuration."""
    from hybrid_vs.calibration.tcp import TcpParams, load_tcp, save_tcp
    cfg = build_sim_config(build, sim_cfg)
    calibration, cal_path = calibration_for_build(build, cfg, directory=directory, kinematics=kinematics)
    params = {**_procedure_params(), "tcp": asdict(TcpParams()), "tool": tool}
    if kinematics is not None:
        params["factory_kinematics"] = {k: list(v) for k, v in sorted(kinematics.items())}
    path = (directory or cache_dir()) / f"build{build}-{cache_key(cfg, params)}-tcp-{tool}.yaml"
    header = (f"# The {tool} tool's tip as the wrist stereo measures it on build {build}, on the\n"
              f"# calibration {cal_path.name}; by hybrid_vs.calibration.tcp, cached by hybrid_vs.experiments.builds.\n")
    return _cached(path, lambda: _tcp_in_sim(cfg, tool, calibration, kinematics),
                   lambda t, p: save_tcp(t, p, header=header), load_tcp), path


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.experiments.builds",
                                     description="Calibrate a build (cached) and print where its calibration is.")
    parser.add_argument("--build", type=int, required=True, help="mount_error.seed of the cell as built")
    from hybrid_vs.calibration.procedure import REGISTRATIONS
    parser.add_argument("--kinect-fit", choices=REGISTRATIONS, default=None,
                        help="how the Kinects are registered: rigid (the paper's method) or bundle (poses and depth "
                             "corrections in one fit; the default)")
    parser.add_argument("--factory-kinematics", default=None, metavar="FILE",
                        help="write the simulated arm's factory calibration to FILE (ur_calibration's format, for "
                             "kinematics_file:=) and calibrate the build on that model of the arm")
    from hybrid_vs.description import TOOLS
    parser.add_argument("--tcp", default=None, choices=TOOLS, metavar="TOOL",
                        help="also measure TOOL's tip with the wrist stereo (hybrid_vs.calibration.tcp) and print "
                             f"where that file is ({', '.join(TOOLS)})")
    args = parser.parse_args(argv)
    kinematics = None
    if args.factory_kinematics:
        from hybrid_vs.factory_kinematics import save_factory_kinematics
        from hybrid_vs.sim.simulation import factory_kinematics
        kinematics = factory_kinematics(build_sim_config(args.build))
        save_factory_kinematics(args.factory_kinematics, kinematics)
    try:
        _, path = calibration_for_build(args.build, registration=args.kinect_fit, kinematics=kinematics)
        print(path)
        if args.tcp is not None:
            if args.kinect_fit is not None:
                parser.error("--tcp goes with the default --kinect-fit only")
            print(tcp_for_build(args.build, args.tcp, kinematics=kinematics)[1])
    except ConfigError as err:
        parser.error(str(err))
    return 0


if __name__ == "__main__":
    sys.exit(main())
