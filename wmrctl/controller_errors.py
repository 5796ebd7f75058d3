"""The errors of the controller interface: an unknown name, a broken plug-in, failing user code.

A leaf below the registry and the controllers' interface (:mod:`wmrctl.controllers.spec`,
:mod:`wmrctl.controllers.guarded`), which both raise them: neither needs the other for that.
"""

from __future__ import annotations


class UnknownControllerError(ValueError):
    """A controller name that is not registered; the message names the registered ones."""


class PluginError(ValueError):
    """A plug-in that cannot be loaded, or a controller that breaks the contract."""


class UserCodeError(RuntimeError):
    """A controller's own code failed while it ran: its law, update, setup or initial state.

    Raised by the guarded calls of :mod:`wmrctl.controllers.guarded` (every engine calls the
    controller through them) when the code raises (``SystemExit`` and a ``KeyboardInterrupt``
    of its own included) or returns what the contract forbids, at any sample. The message is one
    line naming the controller, the run(s), the sample time, what failed and where in the
    user's file; ``traceback`` keeps the full traceback text for ``wmrctl --debug`` (text, so
    that the error crosses a process boundary intact).

    Parameters
    ----------
    controller : str
        The controller's name.
    what : str
        Which function and what went wrong (``"law raised ZeroDivisionError: ..."``).
    t : float, optional
        Sample time [s] (None: not at a sample, e.g. ``setup``).
    where : str, optional
        ``file:line`` of the user's code, when known.
    traceback : str, optional
        The formatted traceback.
    runs : str, optional
        Which runs (``"run 0"``, ``"runs 0-999"``); set by the execution layer from the task.
    raised : str, optional
        Name of the exception the code raised; empty when it returned what the contract forbids.
    """

    def __init__(self, controller, what, t=None, where="", traceback="", runs="", raised=""):
        self.controller, self.what, self.t = controller, what, t
        self.where, self.traceback, self.runs = where, traceback, runs
        self.raised = raised
        super().__init__(self._message())

    def _message(self):
        head = f"controller {self.controller!r}"
        if self.runs:
            head += f", {self.runs}"
        if self.t is not None:
            head += f", t = {self.t:.6g} s"
        tail = f" ({self.where})" if self.where else ""
        return f"{head}: {self.what}{tail}"

    def in_task(self, label):
        """This error with the runs of the task ``label`` (``"<controller> runs 0-999"``)."""
        prefix = f"{self.controller} "
        if not self.runs and label.startswith(prefix):
            self.runs = label[len(prefix) :]
            self.args = (self._message(),)
        return self

    def __reduce__(self):
        fields = (self.controller, self.what, self.t, self.where, self.traceback, self.runs)
        return (type(self), (*fields, self.raised))
