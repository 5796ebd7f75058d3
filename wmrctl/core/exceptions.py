"""Errors of the simulated world."""


class DivergedError(RuntimeError):
    """The simulated robot left the finite world: a non-finite pose or command."""

    def __init__(self, t, what):
        super().__init__(f"simulation diverged at t = {t:.4g} s: {what}")
        self.time = float(t)


class NoDesignError(ValueError):
    """A controller has no design at these settings, e.g. no stabilising LQR gain at this dt.

    A finding about the settings (the sampled design model is not stabilisable there), not a
    failure of the code: the linearisation studies record it at that dt and the commands say
    it in one line. ``dt`` is the sample time [s] it was found at.
    """

    def __init__(self, message, dt):
        super().__init__(message)
        self.dt = float(dt)
