"""The simulated arm's controllers: trajectory execution, velocity commands, and every refusal."""
import numpy as np
import pytest

from hybrid_vs.arm.controllers import TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER, SwitchRefused
from hybrid_vs.arm.trajectory import ArmLimits, CommandRefused, Trajectory, check_trajectory, trajectory_from_points
from hybrid_vs.config import load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.kinematics import IKSolver, load_ur_model
from hybrid_vs.sim.arm_controller import ArmController
from hybrid_vs.urdf_chain import UrdfModel

UR = load_ur_model()
NAMES = list(UR.joint_names)
HOME = np.array(load_config("scenarios")["defaults"]["home_q"])
DT = 0.004


@pytest.fixture(scope="module")
def tip_of():
    solver = IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")
    return lambda q: solver.fk(q)[:3, 3]


def make_limits(tcp_speed_limit=0.25):
    bounds = load_config("workcell")["bounds"]
    return ArmLimits(tuple(NAMES), np.asarray(UR.lower), np.asarray(UR.upper), np.asarray(UR.velocity_limit),
                     np.asarray(UR.acceleration_limit), np.asarray(bounds["lower"], float),
                     np.asarray(bounds["upper"], float), tcp_speed_limit)


@pytest.fixture
def controller(tip_of):
    return ArmController(make_limits(), tip_of, HOME.copy())


def velocity_mode(ctrl):
    """Switch ``ctrl`` from the trajectory controller to the velocity controller, as a client must."""
    ctrl.switch_controllers([VELOCITY_CONTROLLER], [TRAJECTORY_CONTROLLER])
    return ctrl


def run(ctrl, seconds, t0=0.0):
    t = t0
    for _ in range(int(round(seconds / DT))):
        t += DT
        ctrl.step(t, DT)
    return t


def small_move(offset=(0.05, -0.04, 0.03, 0.05, -0.05, 0.08), duration=2.0):
    goal = HOME + np.asarray(offset)
    return trajectory_from_points(NAMES, NAMES, [goal.tolist()], [duration], [[0.0] * 6])


def test_trajectory_reaches_goal_within_1_mrad(controller):
    traj = small_move()
    goal = traj.positions[-1].copy()
    controller.command_trajectory(traj, now=0.0)
    run(controller, 2.5)
    assert np.max(np.abs(controller.q - goal)) < 1e-3
    assert np.max(np.abs(controller.qd)) < 1e-6


def test_points_in_any_joint_order_are_reordered(controller):
    goal = HOME + 0.03
    order = NAMES[::-1]
    traj = trajectory_from_points(NAMES, order, [goal[::-1].tolist()], [1.5])
    np.testing.assert_allclose(traj.positions[0], goal)


def test_new_trajectory_replaces_the_executing_one(controller):
    controller.command_trajectory(small_move(duration=3.0), now=0.0)
    t = run(controller, 1.0)
    second = small_move(offset=(-0.04, 0.03, -0.02, 0.0, 0.04, -0.05), duration=2.0)
    controller.command_trajectory(second, now=t)
    run(controller, 3.0, t)
    assert np.max(np.abs(controller.q - second.positions[-1])) < 1e-3


@pytest.mark.parametrize("names, positions, times, match", [
    (NAMES[:5], [[0.0] * 5], [1.0], "missing"),
    (NAMES[:5] + ["bogus_joint"], [[0.0] * 6], [1.0], "unknown"),
    (NAMES[:5] + [NAMES[0]], [[0.0] * 6], [1.0], "repeated"),
    (NAMES, [[0.0] * 5], [1.0], "5 positions"),
    (NAMES, [[0.0, 0.0, float("nan"), 0.0, 0.0, 0.0]], [1.0], "non-finite"),
    (NAMES, [[0.0] * 6, [0.0] * 6], [1.0, 1.0], "increasing"),
    (NAMES, [[0.0] * 6], [float("inf")], "finite"),
    (NAMES, [], [], "no points"),
])
def test_malformed_trajectories_are_refused(names, positions, times, match):
    with pytest.raises(CommandRefused, match=match):
        trajectory_from_points(NAMES, names, positions, times)


def refused(controller, traj, match):
    before = controller.q.copy()
    with pytest.raises(CommandRefused, match=match):
        controller.command_trajectory(traj, now=0.0)
    assert controller.trajectory is None
    run(controller, 0.5)
    np.testing.assert_array_equal(controller.q, before)  # the arm carried on (at rest)


def test_position_beyond_a_limit_is_refused(controller):
    goal = HOME.copy()
    goal[2] = 3.3  # elbow limit is pi
    refused(controller, trajectory_from_points(NAMES, NAMES, [goal.tolist()], [20.0]), "beyond its limits")


def test_too_fast_is_refused(controller):
    goal = HOME.copy()
    goal[5] += 1.0  # wrist 3 rotates 1 rad in 0.1 s: 10 rad/s
    refused(controller, trajectory_from_points(NAMES, NAMES, [goal.tolist()], [0.1]), "rad/s")


def test_given_velocity_over_the_limit_is_refused(controller):
    goal = HOME + 0.01
    traj = trajectory_from_points(NAMES, NAMES, [goal.tolist()], [1.0], [[0.0, 0.0, 0.0, 0.0, 0.0, 5.0]])
    refused(controller, traj, "velocity")


def test_acceleration_over_the_limit_is_refused(controller):
    goal = HOME + 0.01
    traj = trajectory_from_points(NAMES, NAMES, [goal.tolist()], [1.0], [[0.0] * 6], [[0.0] * 5 + [50.0]])
    refused(controller, traj, "acceleration")


def test_tcp_speed_over_the_limit_is_refused(tip_of):
    ctrl = ArmController(make_limits(tcp_speed_limit=0.05), tip_of, HOME.copy())
    refused(ctrl, small_move(offset=(0.3, 0.0, 0.0, 0.0, 0.0, 0.0), duration=1.0), "TCP speed")


@pytest.mark.parametrize("tip_xyz", [(-0.15, 0.0, 0.12), (-0.15, -0.95, 0.6)])
def test_tip_leaving_the_bounds_is_refused(controller, solver, tip_xyz):
    goal_pose = solver.fk(HOME)
    goal_pose[:3, 3] = tip_xyz  # below the 0.2 m floor of the box; beyond y = -0.9
    goal = solver.solve(goal_pose, HOME)
    assert goal is not None
    refused(controller, trajectory_from_points(NAMES, NAMES, [goal.tolist()], [30.0]), "bounds")


def test_first_point_at_time_zero_away_from_the_arm_is_refused(controller):
    goal = HOME + 0.2
    refused(controller, trajectory_from_points(NAMES, NAMES, [goal.tolist(), goal.tolist()], [0.0, 5.0]), "t=0")


def test_refusals_are_counted(controller):
    goal = HOME.copy()
    goal[2] = 4.0
    for _ in range(3):
        with pytest.raises(CommandRefused):
            controller.command_trajectory(trajectory_from_points(NAMES, NAMES, [goal.tolist()], [20.0]), 0.0)
    assert controller.refusals["trajectory"] == 3


def test_a_velocity_command_persists_until_the_next_as_the_drivers_does(controller):
    velocity_mode(controller)
    controller.command_velocity([0.0, 0.0, 0.0, 0.0, 0.0, 0.3], now=0.0)
    t = run(controller, 1.0)
    assert controller.qd[5] == pytest.approx(0.3)
    assert controller.q[5] - HOME[5] > 0.25
    assert controller.busy
    controller.command_velocity([0.0] * 6, now=t)      # the client stops it
    run(controller, 0.5, t)
    assert np.max(np.abs(controller.qd)) < 1e-9
    assert not controller.busy                         # a zero command persists, and holds the arm


def test_velocity_commands_go_only_to_the_velocity_controller_when_it_runs(controller):
    with pytest.raises(CommandRefused, match="joint_group_vel_controller is not running"):
        controller.command_velocity([0.0] * 6, now=0.0)
    velocity_mode(controller)
    with pytest.raises(CommandRefused, match="scaled_pos_joint_traj_controller is not running"):
        controller.command_trajectory(small_move(), now=0.0)
    assert controller.refusals == {"velocity": 1, "trajectory": 1}


def test_switching_drops_what_the_stopped_controller_executes(controller):
    controller.command_trajectory(small_move(duration=2.0), now=0.0)
    t = run(controller, 0.5)
    velocity_mode(controller)
    assert controller.trajectory is None
    t = run(controller, 0.5, t)
    assert np.max(np.abs(controller.qd)) < 1e-9     # at rest, at zero velocity
    controller.command_velocity([0.0, 0.0, 0.0, 0.0, 0.0, 0.3], now=t)
    t = run(controller, 0.2, t)
    controller.switch_controllers([TRAJECTORY_CONTROLLER], [VELOCITY_CONTROLLER])
    run(controller, 0.5, t)
    assert np.max(np.abs(controller.qd)) < 1e-9


def test_a_refused_switch_changes_nothing(controller):
    controller.command_trajectory(small_move(duration=2.0), now=0.0)
    with pytest.raises(SwitchRefused, match="both claim"):
        controller.switch_controllers([VELOCITY_CONTROLLER], [])
    assert controller.running == TRAJECTORY_CONTROLLER and controller.trajectory is not None
    controller.set_halted("the robot program is not running")
    with pytest.raises(SwitchRefused, match="not running"):
        controller.switch_controllers([VELOCITY_CONTROLLER], [TRAJECTORY_CONTROLLER])
    assert controller.running == TRAJECTORY_CONTROLLER


def test_a_velocity_timeout_when_one_is_set_stops_the_arm(tip_of):
    controller = velocity_mode(ArmController(make_limits(), tip_of, HOME.copy(), velocity_timeout_s=0.1))
    v = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
    controller.command_velocity(v, now=0.0)
    run(controller, 0.08)
    assert controller.qd[5] > 0.2
    t = run(controller, 0.5, 0.08)  # no new command: older than 0.1 s, the arm stops
    assert abs(controller.qd[5]) < 1e-9
    moved = controller.q[5] - HOME[5]
    assert 0.0 < moved < 0.3 * 0.1 + 0.05
    assert t > 0.5


@pytest.mark.parametrize("cmd, match", [
    ([0.1] * 5, "5 values"),
    ([0.0, 0.0, float("nan"), 0.0, 0.0, 0.0], "non-finite"),
    ([0.0, 0.0, 0.0, 0.0, 0.0, 9.0], "exceeds"),
])
def test_bad_velocity_commands_are_refused(controller, cmd, match):
    velocity_mode(controller)
    with pytest.raises(CommandRefused, match=match):
        controller.command_velocity(cmd, now=0.0)
    assert controller.refusals["velocity"] == 1


def test_executed_motion_respects_velocity_and_acceleration_limits(controller):
    # Linear interpolation through sharp corners: the executor smooths them within the limits.
    pts = [HOME + d for d in (np.r_[0.2, 0, 0, 0, 0, 0], np.r_[0.2, 0.1, 0, 0, 0, 0], HOME * 0)]
    pts[-1] = HOME.copy()
    traj = trajectory_from_points(NAMES, NAMES, [p.tolist() for p in pts], [1.0, 2.0, 3.5])
    controller.command_trajectory(traj, now=0.0)
    t, prev_qd = 0.0, controller.qd.copy()
    limits = make_limits()
    for _ in range(1000):
        t += DT
        _, qd = controller.step(t, DT)
        assert np.all(np.abs(qd) <= limits.velocity + 1e-9)
        assert np.all(np.abs(qd - prev_qd) <= limits.acceleration * DT + 1e-9)
        prev_qd = qd


def test_velocity_mode_never_leaves_the_bounds(controller, tip_of):
    velocity_mode(controller)
    limits = make_limits()
    t = 0.0
    for _ in range(3000):  # keep pushing the shoulder lift for 12 s
        controller.command_velocity([0.0, 0.4, 0.0, 0.0, 0.0, 0.0], now=t)
        t += DT
        controller.step(t, DT)
        assert limits.within_bounds(tip_of(controller.q), margin=-2e-3)
    assert controller.refusals.get("velocity", 0) >= 1


def test_trajectory_sample_interpolation_modes():
    times = np.array([0.0, 1.0])
    pos = np.array([[0.0] * 6, [1.0] * 6])
    linear = Trajectory(times, pos)
    cubic = Trajectory(times, pos, velocities=np.zeros((2, 6)))
    quintic = Trajectory(times, pos, velocities=np.zeros((2, 6)), accelerations=np.zeros((2, 6)))
    assert linear.sample(0.25)[0][0] == pytest.approx(0.25)
    assert cubic.sample(0.5)[0][0] == pytest.approx(0.5)
    assert cubic.sample(0.25)[0][0] == pytest.approx(3 * 0.25**2 - 2 * 0.25**3)
    s = 0.25
    assert quintic.sample(s)[0][0] == pytest.approx(10 * s**3 - 15 * s**4 + 6 * s**5)
    assert quintic.sample(2.0)[0][0] == pytest.approx(1.0)


def test_rest_to_rest_respects_every_limit(tip_of):
    from hybrid_vs.arm.trajectory import check_trajectory, rest_to_rest
    limits = make_limits()
    goal = HOME + np.array([0.6, -0.3, 0.4, 0.5, -0.5, 1.2])
    traj = rest_to_rest(HOME, goal, limits, tip_of, fraction=0.8)
    check_trajectory(traj, limits, tip_of)  # raises CommandRefused if a limit is broken
    slow = rest_to_rest(HOME, goal, limits, tip_of, fraction=0.8, max_tip_speed=0.05)
    assert slow.duration > traj.duration
    np.testing.assert_allclose(slow.sample(slow.duration)[0], goal)


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
def test_sample_many_equals_sample_at_each_time(kind):
    rng = np.random.default_rng(3)
    times = np.array([0.0, 0.4, 1.1, 2.0])
    pos = HOME + rng.normal(0.0, 0.1, (4, 6))
    vel = None if kind == "linear" else rng.normal(0.0, 0.2, (4, 6))
    acc = rng.normal(0.0, 0.5, (4, 6)) if kind == "quintic" else None
    traj = Trajectory(times, pos, vel, acc)
    ts = np.concatenate([[-0.1, 0.0], np.linspace(0.0, 2.0, 57), [2.0, 2.5]])
    qs, qds = traj.sample_many(ts)
    for t, q, qd in zip(ts, qs, qds):
        q1, qd1 = traj.sample(float(t))
        np.testing.assert_allclose(q, q1, atol=1e-12)
        np.testing.assert_allclose(qd, qd1, atol=1e-12)


@pytest.mark.parametrize("tip_xyz", [(-0.15, 0.0, 0.12), None])
def test_the_batched_tip_check_agrees_with_the_per_sample_one(solver, tip_xyz):
    """Given tips_of (all samples in one forward-kinematics pass), check_trajectory refuses and
    passes what it does with the tip computed per sample, with the same reason."""
    goal = HOME + np.array([0.05, -0.04, 0.03, 0.05, -0.05, 0.08])
    if tip_xyz is not None:
        pose = solver.fk(HOME)
        pose[:3, 3] = tip_xyz
        goal = solver.solve(pose, HOME)
    traj = trajectory_from_points(NAMES, NAMES, [HOME.tolist(), goal.tolist()], [0.0, 30.0])
    limits = make_limits()
    outcomes = []
    for batch in (None, lambda qs: solver.fk_batch(qs)[:, :3, 3]):
        try:
            check_trajectory(traj, limits, lambda q: solver.fk(q)[:3, 3], tips_of=batch)
            outcomes.append("passed")
        except CommandRefused as err:
            outcomes.append(str(err))
    assert outcomes[0] == outcomes[1]
    assert ("bounds" in outcomes[0]) == (tip_xyz is not None)


def test_at_half_speed_scaling_a_trajectory_takes_twice_as_long(controller, tip_of):
    half = ArmController(make_limits(), tip_of, HOME.copy())
    half.set_speed_scaling(0.5)
    for ctrl in (controller, half):
        ctrl.command_trajectory(small_move(duration=2.0), now=0.0)
    run(controller, 2.2)
    t = run(half, 2.2)
    goal = small_move().positions[-1]
    assert np.max(np.abs(controller.q - goal)) < 1e-3
    assert np.max(np.abs(half.q - goal)) > 0.01      # half way along in time
    run(half, 2.2, t)
    assert np.max(np.abs(half.q - goal)) < 1e-3


def test_at_zero_speed_scaling_the_arm_rests_and_goes_on_when_it_returns(controller):
    controller.command_trajectory(small_move(duration=2.0), now=0.0)
    t = run(controller, 0.8)
    controller.set_speed_scaling(0.0)
    t = run(controller, 0.3, t)           # it decelerates to the reference, which has stopped
    held = controller.q.copy()
    t = run(controller, 1.0, t)
    np.testing.assert_allclose(controller.q, held, atol=1e-9)
    assert controller.trajectory is not None   # nothing dropped
    controller.set_speed_scaling(1.0)
    run(controller, 1.6, t)
    assert np.max(np.abs(controller.q - small_move().positions[-1])) < 1e-3
    with pytest.raises(ValueError, match="not in"):
        controller.set_speed_scaling(1.5)


def test_a_halted_controller_drops_its_trajectory_and_refuses_commands(controller):
    controller.command_trajectory(small_move(duration=2.0), now=0.0)
    t = run(controller, 0.5)
    controller.set_halted("protective stop")
    assert controller.trajectory is None
    with pytest.raises(CommandRefused, match="stopped: protective stop"):
        controller.command_trajectory(small_move(duration=2.0), now=t)
    with pytest.raises(CommandRefused, match="stopped"):
        controller.command_velocity([0.0] * 6, now=t)
    run(controller, 0.5, t)
    assert np.max(np.abs(controller.qd)) < 1e-9     # at rest
    controller.set_halted("")
    controller.command_trajectory(small_move(duration=2.0), now=t)


def test_a_trajectory_is_done_replaced_or_aborted(controller):
    controller.command_trajectory(small_move(duration=1.0), now=0.0)
    first = controller.trajectory_id
    assert controller.trajectory_state(first) == "executing"
    t = run(controller, 1.3)
    assert controller.trajectory_state(first) == "done"
    controller.command_trajectory(small_move(offset=(0.0,) * 6, duration=1.0), now=t)
    second = controller.trajectory_id
    assert controller.trajectory_state(first) == "replaced"
    velocity_mode(controller)                          # stopping the controller drops it too
    assert controller.trajectory_state(second) == "replaced"
    controller.switch_controllers([TRAJECTORY_CONTROLLER], [controller.running])
    controller.command_trajectory(small_move(offset=(0.0,) * 6, duration=1.0), now=t)
    third = controller.trajectory_id
    controller.set_halted("protective stop")
    assert controller.trajectory_state(third) == "aborted"
