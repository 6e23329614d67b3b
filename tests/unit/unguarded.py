"""A controller that is not a ``GuardedLaw``, for the tests of ``runtime.sim.run``'s general loop."""


class Wrapped:
    """Steps a law through ``step(t, Measurement)`` only: ``run`` gives it a Measurement every
    sample, as it would somebody else's controller."""

    def __init__(self, law):
        self.law, self.dt = law, law.dt

    def reset(self):
        self.law.reset()

    def step(self, t, m):
        return self.law.step(t, m)
