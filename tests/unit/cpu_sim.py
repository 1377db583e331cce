"""What the unit tests that run a shot share: a CPU simulation of a loaded shot and its dynamic
particles' arrays. (Imported by file name: tests/unit is on the path of its own test modules.)"""


def simulation(shot):
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    return Simulation(shot, "cpu")


def dynamic(sim, name):
    """Field `name` of the dynamic particles (boundary particles left out), as numpy."""
    s = sim.state
    return getattr(s, name).to_numpy()[s.n_boundary : s.n]
