"""Errors of the simulated world."""


class DivergedError(RuntimeError):
    """The simulated robot left the finite world: a non-finite pose or command."""

    def __init__(self, t, what):
        super().__init__(f"simulation diverged at t = {t:.4g} s: {what}")
        self.time = float(t)
