"""Only the simulator and the scoring read the simulator's truth (true poses, mount errors, the
targets' true positions): perception, calibration, the Master, planning and the nodes that run
on a real cell estimate everything from the sensors."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# Names through which the truth is read: the true sensor poses and mount errors (sim.world),
# the targets' true poses, the truth topics and the stages' truth.
TRUTH = re.compile(r"\b(kinect_pose|stereo_pose|_?mount_error|build_seed|prop_pose|fixed_target_pose|"
                   r"target_truth|goal_truth|TruthSample|world_T_target_true)\b|\.truth\(")
# The simulator, the experiments (scoring and fault injection), the bag's scoring, and the
# nodes that stand for the simulator and the scoring in the graph.
ALLOWED = ("src/hybrid_vs/sim/", "src/hybrid_vs/experiments/",
           "scripts/pybullet_bridge", "scripts/experiment_runner", "scripts/tracking_runner", "scripts/follow_runner")


def sources() -> list[Path]:
    files = sorted((ROOT / "src" / "hybrid_vs").rglob("*.py"))
    files += sorted(p for p in (ROOT / "scripts").iterdir() if p.is_file() and p.suffix in ("", ".py"))
    return files


def test_no_module_outside_the_simulator_and_the_scoring_reads_the_truth():
    offenders = []
    for path in sources():
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(ALLOWED):
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#", 1)[0]
            if TRUTH.search(code):
                offenders.append(f"{rel}:{number}: {line.strip()}")
    assert not offenders, "reads the simulator's truth:\n" + "\n".join(offenders)


def test_the_check_finds_a_read_of_the_truth():
    assert TRUTH.search("pose = sim.world.kinect_pose('kinect1')")
    assert TRUTH.search("rospy.Subscriber('/sim/target_truth', PoseStamped, cb)")
    assert not TRUTH.search("pose = calibration.frame('kinect1_ir_optical_frame')")
    assert len(sources()) > 30
