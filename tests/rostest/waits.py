"""The rostests' one way to wait: until a condition holds, or for an amount of sim time, always
bounded by wall time (the clock may stall) and failing with what was awaited."""
import time

import rospy


def wait_for(predicate, what, wall_timeout_s, poll_s=0.05, lock=None, between=None):
    """Return once ``predicate()`` holds (called under ``lock`` if given; ``between()`` runs after
    each miss); AssertionError naming ``what`` (a string, or a callable saying how far it got)
    after ``wall_timeout_s`` wall seconds or at shutdown."""
    deadline = time.monotonic() + wall_timeout_s
    while time.monotonic() < deadline and not rospy.is_shutdown():
        if lock is not None:
            with lock:
                held = predicate()
        else:
            held = predicate()
        if held:
            return
        if between is not None:
            between()
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {wall_timeout_s:.0f} s waiting for {what() if callable(what) else what}")


def wait_sim(seconds, wall_timeout_s, poll_s=0.02):
    """Return once ``seconds`` of sim time (rospy's clock) have passed; AssertionError if the
    clock does not get there within ``wall_timeout_s`` wall seconds."""
    end = rospy.get_time() + seconds
    wait_for(lambda: rospy.get_time() >= end, f"{seconds:.1f} s of sim time", wall_timeout_s, poll_s)


def wait_for_new_file(path, started_wall_s, wall_timeout_s, poll_s=0.5):
    """Wait until ``path`` is written after ``started_wall_s`` (time.time(); not one an earlier run
    left) or ``wall_timeout_s`` wall seconds pass; the ROS nodes seen meanwhile. The caller
    asserts the file is there (:func:`is_new`)."""
    import rosnode  # here: the other waits need no master's node list

    deadline = time.monotonic() + wall_timeout_s
    nodes = set()
    while not is_new(path, started_wall_s) and time.monotonic() < deadline and not rospy.is_shutdown():
        nodes |= set(rosnode.get_node_names())
        time.sleep(poll_s)
    return nodes


def is_new(path, started_wall_s):
    """Whether ``path`` exists and was written after ``started_wall_s`` (time.time())."""
    return path.exists() and path.stat().st_mtime >= started_wall_s
