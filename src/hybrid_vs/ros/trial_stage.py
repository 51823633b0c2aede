"""The experiment runners' side of the bridge's stage (the sim/trial action,
hybrid_vs/TrialStage; hybrid_vs.sim.staging): one BEGIN or END at a time, each waited for with
a wall-clock timeout, since the simulator's clock may stand still while nothing steps it."""
from __future__ import annotations

import time
from typing import Callable

import actionlib
import rospy
from actionlib_msgs.msg import GoalStatus

from hybrid_vs.msg import TrialStageAction, TrialStageGoal

STATUS_NAMES = {v: k for k, v in vars(GoalStatus).items() if k.isupper() and isinstance(v, int)}
FINISHED = (GoalStatus.SUCCEEDED, GoalStatus.ABORTED, GoalStatus.REJECTED, GoalStatus.PREEMPTED,
            GoalStatus.RECALLED, GoalStatus.LOST)
POLL_S = 0.02   # wall s between two looks at the goal's state


class StageTimeout(RuntimeError):
    """The bridge's stage (or another node the runner waits for) did not answer in time."""


class TrialStageClient:
    """Calls the stage on ``action`` (relative to the node's namespace)."""

    def __init__(self, action: str = "sim/trial") -> None:
        self.client = actionlib.SimpleActionClient(action, TrialStageAction)

    def wait_for_server(self, timeout_wall_s: float) -> None:
        """StageTimeout if no server answers within ``timeout_wall_s``."""
        deadline = time.monotonic() + timeout_wall_s
        while not self.client.wait_for_server(rospy.Duration(0.05)):   # sim s; the clock runs by now
            if rospy.is_shutdown() or time.monotonic() > deadline:
                raise StageTimeout("no sim/trial action server (is the bridge running with ~staged?)")

    def call(self, phase: int, trial: int, timeout_wall_s: float,
             doing: Callable[[str], None] = lambda _what: None) -> tuple[bool, str]:
        """Ask for trial ``trial``'s BEGIN or END (``phase``) and wait for its result: (ok, why).
        StageTimeout if none comes within ``timeout_wall_s`` or the stage did not take it (a
        set-up the arm refused comes back as ok False). ``doing`` is told what is awaited."""
        what = f"sim/trial {'BEGIN' if phase == TrialStageGoal.BEGIN else 'END'} {trial}"
        doing(f"waiting for {what}")
        self.client.send_goal(TrialStageGoal(trial=trial, phase=phase))
        deadline = time.monotonic() + max(0.0, timeout_wall_s)
        while True:   # the status can say done before the result has come (two topics): wait for both
            state, result = self.client.get_state(), self.client.get_result()
            if state in FINISHED and (result is not None or state == GoalStatus.LOST):
                break
            if rospy.is_shutdown():
                raise StageTimeout(f"shut down while waiting for {what}")
            if time.monotonic() > deadline:
                raise StageTimeout(f"no {what} within {timeout_wall_s:.0f} s")
            time.sleep(POLL_S)
        if result is None or state not in (GoalStatus.SUCCEEDED, GoalStatus.ABORTED):
            raise StageTimeout(f"{what}: the stage did not take it (goal status {STATUS_NAMES.get(state, state)}"
                               f"{': ' + result.why if result is not None and result.why else ''})")
        if not result.ok:
            rospy.logerr("trial %d: %s", trial, result.why)
        return bool(result.ok), str(result.why)
