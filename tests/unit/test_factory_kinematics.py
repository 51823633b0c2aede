"""The factory kinematic calibration (ur_calibration's file): the URDF takes its joint origins,
and the IK solver solves on that chain, seeded by the nominal closed form."""
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.factory_kinematics import (
    LINK_JOINTS,
    apply_factory_kinematics,
    kinematics_label,
    load_factory_kinematics,
)
from hybrid_vs.kinematics import IKSolver, pose_error
from hybrid_vs.urdf_chain import UrdfModel

HOME = np.array([-0.977, -0.422, -2.047, -0.672, -0.594, -1.571])


def nominal_origins():
    """The workcell URDF's six arm joint origins, as ur_calibration would write them."""
    joints = {j.get("name"): j for j in ET.fromstring(workcell_urdf("touch")).iter("joint")}
    out = {}
    for link, joint in LINK_JOINTS.items():
        origin = joints[joint].find("origin")
        x, y, z = (float(v) for v in origin.get("xyz").split())
        roll, pitch, yaw = (float(v) for v in origin.get("rpy").split())
        out[link] = dict(x=x, y=y, z=z, roll=roll, pitch=pitch, yaw=yaw)
    return out


def write(tmp_path, kin):
    path = tmp_path / "kinematics.yaml"
    path.write_text(yaml.safe_dump({"kinematics": {**kin, "hash": "calib_1234"}}))
    return path


def calibrated(tmp_path, rng_seed=3, size_m=4e-4, size_rad=3e-3):
    """A factory file off the nominal by deviations of a real UR's size (DRIVERS.md)."""
    rng = np.random.default_rng(rng_seed)
    kin = nominal_origins()
    for entry in kin.values():
        for key in ("x", "y", "z"):
            entry[key] += float(rng.uniform(-size_m, size_m))
        for key in ("roll", "pitch", "yaw"):
            entry[key] += float(rng.uniform(-size_rad, size_rad))
    return write(tmp_path, kin)


def solver_for(path, **kw):
    urdf = apply_factory_kinematics(workcell_urdf("touch"), load_factory_kinematics(path))
    return IKSolver(UrdfModel.from_string(urdf), "world", "tip", **kw)


def test_the_nominal_file_is_the_dh_arm(tmp_path):
    solver = solver_for(write(tmp_path, nominal_origins()))
    assert solver.chain_kinematics is None


def test_a_calibrated_file_needs_the_calibrated_solver(tmp_path):
    with pytest.raises(ValueError, match="calibrated=True"):
        solver_for(calibrated(tmp_path))


def test_the_calibrated_chain_in_numpy_agrees_with_kdl(tmp_path):
    solver = solver_for(calibrated(tmp_path), calibrated=True)
    assert solver.chain_kinematics is not None
    rng = np.random.default_rng(0)
    qs = HOME + rng.uniform(-0.6, 0.6, size=(20, 6))
    batch = solver.fk_batch(qs)
    for q, T in zip(qs, batch):
        np.testing.assert_allclose(T, solver.fk(q), atol=1e-9)
        pose, jac = solver.pose_and_jacobian(q)
        np.testing.assert_allclose(pose, solver.fk(q), atol=1e-9)
        np.testing.assert_allclose(jac, solver.jacobian(q), atol=1e-9)
    # and the calibrated arm is not the nominal one: millimetres apart at the tip
    nominal = IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")
    assert np.linalg.norm(batch[0][:3, 3] - nominal.fk(qs[0])[:3, 3]) > 5e-4


def test_ik_on_the_calibrated_chain_reaches_its_goals(tmp_path):
    solver = solver_for(calibrated(tmp_path), calibrated=True)
    rng = np.random.default_rng(1)
    reached = 0
    for _ in range(30):
        q_true = HOME + rng.uniform(-0.5, 0.5, 6)
        goal = solver.fk(q_true)
        q = solver.solve(goal, HOME)
        if q is not None:
            dp, dr = pose_error(solver.fk(q), goal)
            assert dp < 1e-6 and dr < 1e-6
            reached += 1
    assert reached >= 28   # as the nominal solver does on the nominal arm


@pytest.mark.parametrize("change, match", [
    (lambda k: k.pop("wrist_2"), "wrist_2"),
    (lambda k: k["forearm"].pop("yaw"), "yaw"),
    (lambda k: k["forearm"].update(yaw="x"), "yaw"),
    (lambda k: k.update(elbow={}), "elbow"),
])
def test_a_bad_file_is_a_config_error_naming_it(tmp_path, change, match):
    kin = nominal_origins()
    change(kin)
    with pytest.raises(ConfigError, match=match):
        load_factory_kinematics(write(tmp_path, kin))


def test_the_simulated_arms_factory_file_makes_the_model_the_arm_as_built(tmp_path):
    from hybrid_vs.experiments.builds import build_sim_config
    from hybrid_vs.factory_kinematics import save_factory_kinematics
    from hybrid_vs.sim.errors import with_world
    from hybrid_vs.sim.simulation import Simulation, factory_kinematics
    cfg = build_sim_config(3, with_world(load_config("sim"), "paper"))
    origins = factory_kinematics(cfg)
    path = tmp_path / "ur10_calibration.yaml"
    save_factory_kinematics(path, origins)
    loaded = load_factory_kinematics(path)
    assert set(loaded) == set(origins) and all(np.allclose(loaded[j], origins[j]) for j in origins)
    assert str(yaml.safe_load(path.read_text())["kinematics"]["hash"]).startswith("calib_")
    given = Simulation("idle", 0.25, sim_cfg=cfg, enable_cameras=False, kinematics=loaded)
    nominal = Simulation("idle", 0.25, sim_cfg=cfg, enable_cameras=False)
    try:
        rng = np.random.default_rng(0)
        worst_given, worst_nominal = 0.0, 0.0
        for q in HOME + rng.uniform(-0.3, 0.3, (5, 6)):
            given.teleport_arm(q)
            truth = given.true_tip_position()
            worst_given = max(worst_given, float(np.linalg.norm(given.tip_position(q) - truth)))
            worst_nominal = max(worst_nominal, float(np.linalg.norm(nominal.tip_position(q) - truth)))
        assert worst_given < 1e-6 < 5e-4 < worst_nominal   # the nominal model is off by the hidden deviations
        # the model's IK reaches the true arm's poses
        goal = given.model_solver("tip").fk(HOME)
        q = given.model_solver("tip").solve(goal, HOME + 0.05)
        assert q is not None and pose_error(given.model_solver("tip").fk(q), goal)[0] < 1e-5
    finally:
        given.close()
        nominal.close()


def test_without_arm_deviations_the_factory_file_is_the_nominal_arm():
    from hybrid_vs.experiments.builds import build_sim_config
    from hybrid_vs.sim.errors import with_world
    from hybrid_vs.sim.simulation import factory_kinematics
    origins = factory_kinematics(build_sim_config(3, with_world(load_config("sim"), "paper", ("arm_kinematics",))))
    nominal = nominal_origins()
    for link, joint in LINK_JOINTS.items():
        assert np.allclose(origins[joint], [nominal[link][k] for k in ("x", "y", "z", "roll", "pitch", "yaw")])


def test_the_bag_replay_places_the_tip_on_the_runs_model(tmp_path):
    """hybrid_vs.analysis --kinematics-file: the tip the servo knew, as the run's tf had it."""
    from hybrid_vs.experiments import analysis
    from hybrid_vs.experiments.builds import build_sim_config
    from hybrid_vs.sim.errors import with_world
    from hybrid_vs.sim.simulation import factory_kinematics
    cfg = build_sim_config(3, with_world(load_config("sim"), "paper"))
    origins = factory_kinematics(cfg)
    reference = IKSolver(UrdfModel.from_string(apply_factory_kinematics(workcell_urdf("straw"), origins)),
                         "world", "tip", calibrated=True)
    nominal = IKSolver(UrdfModel.from_string(workcell_urdf("straw")), "world", "tip")
    replayed, replayed_nominal = analysis.tip_solver("straw", origins), analysis.tip_solver("straw")
    for q in (HOME, HOME + 0.2):
        assert np.allclose(replayed.fk(q), reference.fk(q), atol=1e-9)
        assert np.allclose(replayed_nominal.fk(q), nominal.fk(q), atol=1e-9)
        assert np.linalg.norm(replayed.fk(q)[:3, 3] - nominal.fk(q)[:3, 3]) > 5e-4
    bag = tmp_path / "run.bag"
    bag.write_bytes(b"")
    bad = tmp_path / "bad.yaml"
    bad.write_text("kinematics: 3\n")
    with pytest.raises(SystemExit) as exit_info:
        analysis.main([str(bag), "--out", str(tmp_path / "out"), "--kinematics-file", str(bad)])
    assert exit_info.value.code == 2


def test_a_result_records_the_factory_calibration_or_the_nominal_kinematics():
    assert (kinematics_label(True), kinematics_label(False)) == ("factory", "nominal")
