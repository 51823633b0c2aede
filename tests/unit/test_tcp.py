"""The tool's tip as the wrist stereo measures it (hybrid_vs.calibration.tcp)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from hybrid_vs.arm.trajectory import default_tcp_speed_limit
from hybrid_vs.calibration import procedure as cr
from hybrid_vs.calibration.cell import CalibrationError
from hybrid_vs.calibration.io import load_calibration
from hybrid_vs.calibration.tcp import TcpParams, TcpResult, apply_tcp, load_tcp, measure_tcp, save_tcp
from hybrid_vs.config import ConfigError
from hybrid_vs.description import workcell_urdf
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.sim.calibration_cell import SimCell, prepare_cell
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.transforms import invert
from hybrid_vs.urdf_chain import UrdfModel, chain_fixed_transform

MOTION = cr.CalibrationParams(motion="jump")
QUICK = TcpParams(frames_per_turn=2)


def test_apply_tcp_moves_the_tip_and_keeps_its_orientation():
    xml = workcell_urdf("straw")
    before = chain_fixed_transform(UrdfModel.from_string(xml), "tool0", "tip")
    p = np.array([0.0021, -0.0034, 0.2962])
    after = chain_fixed_transform(UrdfModel.from_string(apply_tcp(xml, p)), "tool0", "tip")
    np.testing.assert_allclose(after[:3, 3], p, atol=1e-12)
    np.testing.assert_allclose(after[:3, :3], before[:3, :3], atol=1e-12)
    assert apply_tcp(xml, None) == xml
    with pytest.raises(ConfigError, match="tip_joint"):
        apply_tcp(xml.replace('name="tip_joint"', 'name="other_joint"'), p)


def test_the_planner_takes_the_tcp_and_the_tool_as_built_stays_the_design_one():
    p = np.array([0.004, -0.003, 0.295])
    plain = Simulation("straw", default_tcp_speed_limit(), enable_cameras=False)
    moved = Simulation("straw", default_tcp_speed_limit(), enable_cameras=False, tcp=p)
    try:
        q = plain.q.copy()
        tool0 = moved.model_solver("tool0").fk(q)
        np.testing.assert_allclose(moved.tip_position(q), tool0[:3, :3] @ p + tool0[:3, 3], atol=1e-9)
        assert np.linalg.norm(moved.tip_position(q) - plain.tip_position(q)) > 0.004
        np.testing.assert_allclose(moved.true_tip_position(), plain.true_tip_position(), atol=1e-9)
    finally:
        plain.close()
        moved.close()


@pytest.fixture(scope="module")
def straw_cell():
    sim = Simulation("idle", default_tcp_speed_limit(), render_workers=0, tool="straw")
    prepare_cell(sim, MOTION)
    try:
        yield sim, SimCell(sim)
    finally:
        sim.close()


def test_the_straws_tip_is_measured_where_the_stereo_sees_it(straw_cell, tmp_path):
    sim, cell = straw_cell
    calibration = load_calibration()
    result = measure_tcp(cell, "straw", calibration, load_profiles()["marker"], cr.MARKER_RADIUS_M, QUICK, MOTION)
    assert result.tool == "straw" and result.frames == len(QUICK.wrist_turns_rad) * QUICK.frames_per_turn
    assert result.spread_m < 0.001        # the marker turns with the tool: it stays put in the sensor's frame
    # the tip in the true optical frame: across the image to a millimetre, along the depth within the
    # stereo's error at a third of a metre (its planes are 7 mm apart there)
    true_tip = (invert(sim.world.stereo_pose()) @ np.r_[sim.world.link_pose("tip")[:3, 3], 1.0])[:3]
    measured = np.array(result.optical_p_tip_m)
    np.testing.assert_allclose(measured[:2], true_tip[:2], atol=0.001)
    assert abs(measured[2] - true_tip[2]) < 0.006
    # written through the same hand-eye it was measured on
    tool0_T_optical = calibration.frame("stereo_optical_frame").parent_T_child
    np.testing.assert_allclose(result.tool0_p_tip_m, (tool0_T_optical @ np.r_[measured, 1.0])[:3], atol=1e-12)
    np.testing.assert_allclose(result.design_tool0_p_tip_m, (0.0, 0.0, 0.30), atol=1e-9)
    path = tmp_path / "tcp.yaml"
    save_tcp(result, path)
    assert load_tcp(path) == result


def test_a_marker_not_held_on_the_tip_is_refused(straw_cell):
    sim, cell = straw_cell

    class Slipped(SimCell):
        """At the second turn the operator holds the marker 8 mm off the tool's axis."""
        holds = 0

        def hold_on_tip(self, name, offset_m):
            super().hold_on_tip(name, offset_m)
            self.holds += 1
            if self.holds == 2:
                world_T_tip = sim.world.link_pose("tip")
                self.place_target(name, sim.world.prop_pose(name)[:3, 3] + 0.008 * world_T_tip[:3, 0])

    with pytest.raises(CalibrationError, match="not held on the tip"):
        measure_tcp(Slipped(sim), "straw", load_calibration(), load_profiles()["marker"], cr.MARKER_RADIUS_M,
                    QUICK, MOTION)


def test_a_bad_tcp_file_is_refused_with_its_field(tmp_path):
    good = TcpResult("straw", (0.01, -0.01, 0.32), (0.0, 0.0, 0.3), (0.0, 0.0, 0.3), 12, 0.0002).to_dict()
    path = tmp_path / "tcp.yaml"
    for key, value, match in (("tool0_p_tip_m", [0.0, 0.3], "tool0_p_tip_m"),
                              ("optical_p_tip_m", [0.0, 0.0, 5.0], "within 2 m"),
                              ("frames", None, "frames")):
        bad = dict(good)
        if value is None:
            del bad[key]
        else:
            bad[key] = value
        path.write_text(yaml.safe_dump(bad), encoding="utf-8")
        with pytest.raises(ConfigError, match=match):
            load_tcp(path)
    with pytest.raises(ValueError, match="frames_per_turn"):
        TcpParams(frames_per_turn=0)


def test_workcell_description_puts_the_tip_where_the_tcp_file_says(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).resolve().parents[2] / "scripts" / "workcell_description"
    result = TcpResult("straw", (0.011, -0.014, 0.323), (-0.0016, -0.0025, 0.2969), (0.0, 0.0, 0.3), 12, 0.0002)
    path = tmp_path / "tcp.yaml"
    save_tcp(result, path)
    out = subprocess.run([sys.executable, str(script), "--scenario", "straw", "--tcp", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    tip = chain_fixed_transform(UrdfModel.from_string(out.stdout), "tool0", "tip")
    np.testing.assert_allclose(tip[:3, 3], result.tool0_p_tip_m, atol=1e-12)
    wrong = subprocess.run([sys.executable, str(script), "--scenario", "ball", "--tcp", str(path)],
                           capture_output=True, text=True, timeout=60)
    assert wrong.returncode != 0 and "the straw tool's tip, not the touch's" in wrong.stderr
    missing = subprocess.run([sys.executable, str(script), "--scenario", "straw", "--tcp", str(tmp_path / "none")],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode != 0 and "--tcp" in missing.stderr
