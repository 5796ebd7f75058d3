"""Errors of the simulated world."""


class DivergedError(RuntimeError):
    """The simulated robot left the finite world: a non-finite pose or command."""

    def __init__(self, t, what):
        super().__init__(f"simulation diverged at t = {t:.4g} s: {what}")
        self.time = float(t)


class SignalInterrupt(KeyboardInterrupt):
    """Ctrl-C or SIGTERM, raised by wmrctl's own signal handlers (the command line's).

    A plain ``KeyboardInterrupt`` raised where these handlers are in place is then the user's
    code's own (a plug-in's law), a failure of that controller rather than an interruption
    (:func:`wmrctl.controllers.guarded.guard`).
    """
