"""Stepping a simulation in the tests, without the servo."""


def run(sim, stage, max_s=60.0):
    """Step the stage and the simulator until the stage is done; the sim time it took (s)."""
    t0 = sim.time
    stage.step()
    while stage.busy:
        assert sim.time - t0 < max_s, "the stage never finished"
        sim.step()
        stage.step()
    return sim.time - t0
