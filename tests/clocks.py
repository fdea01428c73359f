"""A replaced clock for the tests of the wall-clock stop (``agents.callbacks.clock``): time that
passes by a fixed step at each reading, so that a budget of minutes ends after a known number of
readings without sleeping."""


class StepClock:
    """A clock that reads 0 first and ``step_s`` seconds more at every later reading;
    ``readings`` counts the readings."""

    def __init__(self, step_s):
        self.step_s, self.now, self.readings = float(step_s), 0.0, 0

    def __call__(self):
        self.readings += 1
        self.now += self.step_s
        return self.now - self.step_s
