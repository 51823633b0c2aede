"""Builds: a cell per mount_error.seed, calibrated once and cached, and the runner on it."""
import json

import pytest
from conftest import paper_sim_config

from hybrid_vs.calibration.io import load_calibration
from hybrid_vs.config import ConfigError
from hybrid_vs.experiments import builds, cli
from hybrid_vs.sim.errors import with_world


def test_a_build_is_the_sim_config_with_its_mount_seed():
    cfg = builds.build_sim_config(31)
    assert cfg["mount_error"]["seed"] == 31
    assert builds.build_sim_config(31, cfg) == cfg
    assert builds.cache_key(cfg) != builds.cache_key(builds.build_sim_config(32))
    with pytest.raises(ConfigError):
        builds.build_sim_config(-1)


@pytest.mark.parametrize("world, shipped", [("paper", "calibration.yaml"), ("ideal", "calibration_ideal.yaml")])
def test_the_shipped_build_uses_the_shipped_calibration_of_its_world(tmp_path, world, shipped):
    def never(_cfg):
        raise AssertionError("the shipped build is not calibrated again")
    cfg = with_world(paper_sim_config(), world)
    cal, path = builds.calibration_for_build(builds.shipped_build(), cfg, calibrate=never, directory=tmp_path)
    assert path.name == shipped and not list(tmp_path.iterdir())
    assert cal.center_offset("stereo", "ball") is not None      # measured on the glossy ball


def test_another_build_is_calibrated_once_and_cached(tmp_path):
    calls = []

    def fake(cfg):
        calls.append(cfg["mount_error"]["seed"])
        return load_calibration()
    cal, path = builds.calibration_for_build(31, calibrate=fake, directory=tmp_path)
    again, same = builds.calibration_for_build(31, calibrate=fake, directory=tmp_path)
    assert calls == [31] and path == same and path.parent == tmp_path and "build31-" in path.name
    assert [f.child for f in again.frames] == [f.child for f in cal.frames]
    builds.calibration_for_build(32, calibrate=fake, directory=tmp_path)
    assert calls == [31, 32]


def test_the_runner_runs_on_a_build_and_says_which(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    _, cached = builds.calibration_for_build(31, calibrate=lambda cfg: load_calibration())
    out = tmp_path / "out"
    assert cli.main(["--scenario", "tracking_einh", "--trials", "1", "--seed", "1", "--build", "31",
                     "--out", str(out), "--workers", "0"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["build"] == 31 and summary["calibration_file"] == str(cached)
    assert json.loads((out / "run.json").read_text())["build"] == 31


def test_the_cache_key_follows_the_targets_the_procedure_tracks(monkeypatch):
    """The stereo's offset on the glossy ball is measured with the ball's tracker model, and the
    marker is found by its colour: a change to either is another calibration; to a target the
    procedure does not look at, not."""
    cfg = builds.build_sim_config(21, paper_sim_config())
    key = builds.cache_key(cfg)
    real = builds.load_config

    def edited(change):
        def load(what):
            out = real(what)
            if what == "targets":
                out = json.loads(json.dumps(out))
                change(out)
            return out
        monkeypatch.setattr(builds, "load_config", load)
        try:
            return builds.cache_key(cfg)
        finally:
            monkeypatch.setattr(builds, "load_config", real)

    assert edited(lambda t: t["trackers"]["ball"]["stereo"].update(surface="points")) != key
    assert edited(lambda t: t["profiles"]["marker"].update(open_px=5)) != key
    assert edited(lambda t: t["trackers"]["mouth"].update(min_points=9)) == key


def test_the_cache_key_follows_the_values_not_the_notes_on_where_they_come_from():
    cfg = paper_sim_config()
    noted = with_world(cfg, None)
    noted["errors"]["kinect_wiggling"]["source"] = "another citation"
    changed = with_world(cfg, None)
    changed["errors"]["kinect_wiggling"]["amplitude_m"] = 0.004
    off = with_world(cfg, None, ("kinect_wiggling",))
    key = builds.cache_key(builds.build_sim_config(21, cfg))
    assert builds.cache_key(builds.build_sim_config(21, noted)) == key
    assert builds.cache_key(builds.build_sim_config(21, changed)) != key
    assert builds.cache_key(builds.build_sim_config(21, off)) != key
    assert builds.cache_key(builds.build_sim_config(21, with_world(cfg, "ideal"))) != key


def test_a_build_on_the_arms_factory_kinematics_is_calibrated_and_cached_apart(tmp_path):
    from hybrid_vs.sim.simulation import factory_kinematics
    cfg = builds.build_sim_config(31, paper_sim_config())
    kinematics = factory_kinematics(cfg)
    calls = []

    def fake(c):
        calls.append(c["mount_error"]["seed"])
        return load_calibration()
    _, nominal = builds.calibration_for_build(31, cfg, calibrate=fake, directory=tmp_path)
    _, factory = builds.calibration_for_build(31, cfg, calibrate=fake, directory=tmp_path, kinematics=kinematics)
    _, again = builds.calibration_for_build(31, cfg, calibrate=fake, directory=tmp_path, kinematics=kinematics)
    assert calls == [31, 31] and factory != nominal and again == factory


def test_factory_kinematics_needs_a_build_or_a_calibration(tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(["--scenario", "tracking_einh", "--trials", "1", "--out", str(tmp_path), "--factory-kinematics"])
    assert "--factory-kinematics needs --build" in capsys.readouterr().err


def test_the_nodes_find_a_builds_calibration_on_the_given_factory_kinematics(tmp_path, monkeypatch):
    from hybrid_vs.calibration import io
    from hybrid_vs.factory_kinematics import save_factory_kinematics
    from hybrid_vs.sim.simulation import factory_kinematics
    asked = []

    def fake(build, sim_cfg=None, kinematics=None, **_):
        asked.append((build, kinematics))
        return load_calibration(), tmp_path / "cal.yaml"
    monkeypatch.setattr(builds, "calibration_for_build", fake)
    origins = factory_kinematics(builds.build_sim_config(31, paper_sim_config()))
    path = tmp_path / "ur10_calibration.yaml"
    save_factory_kinematics(path, origins)
    io.resolve_calibration(build=31, world="paper", kinematics_file=path)
    io.resolve_calibration(build=31, world="paper")
    (build, given), (_, none) = asked
    assert build == 31 and none is None
    assert all(given[j] == pytest.approx(origins[j]) for j in origins)
    bad = tmp_path / "bad.yaml"
    bad.write_text("kinematics: {shoulder: {x: 0}}\n")
    with pytest.raises(ConfigError, match="bad.yaml"):
        io.resolve_calibration(build=31, world="paper", kinematics_file=bad)


def test_a_tools_tip_is_measured_once_per_build_and_tool_and_the_runner_takes_it(tmp_path, monkeypatch):
    from hybrid_vs.calibration.tcp import TcpResult
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    builds.calibration_for_build(31, calibrate=lambda cfg: load_calibration())
    calls = []

    def fake(cfg, tool, calibration, kinematics=None):
        calls.append((cfg["mount_error"]["seed"], tool))
        return TcpResult(tool, (0.01, -0.014, 0.32), (0.001, -0.002, 0.297), (0.0, 0.0, 0.3), 12, 0.0002)
    monkeypatch.setattr(builds, "_tcp_in_sim", fake)
    tcp, path = builds.tcp_for_build(31, "pointer")
    again, same = builds.tcp_for_build(31, "pointer")
    assert calls == [(31, "pointer")] and same == path and again == tcp and path.name.endswith("-tcp-pointer.yaml")
    builds.tcp_for_build(31, "straw")
    assert calls == [(31, "pointer"), (31, "straw")]
    out = tmp_path / "out"
    assert cli.main(["--scenario", "tracking_einh", "--trials", "1", "--seed", "1", "--build", "31",
                     "--stereo-tcp", "--out", str(out), "--workers", "0"]) == 0
    assert json.loads((out / "summary.json").read_text())["tcp"] == "stereo"
    assert json.loads((out / "run.json").read_text())["tcp"] == "stereo"
    assert calls == [(31, "pointer"), (31, "straw")]        # the cached tip, not a new measurement
    with pytest.raises(SystemExit):
        cli.main(["--scenario", "straw", "--trials", "1", "--stereo-tcp", "--out", str(out)])
