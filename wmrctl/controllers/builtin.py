"""The built-in controllers, which the registry registers as it registers a user's plug-in."""

from . import backstepping, fuzzy, integral_backstepping, linear, lqr, mpc, pure_pursuit

#: The paper's comparison: its proposed controller and the baseline it compares against. The
#: default set of ``wmrctl compare``, ``montecarlo`` and ``report`` (the report's claims are
#: about these two roles); every other registered controller is shown beside them on request.
PAPER_PAIR = (fuzzy.CONTROLLER.name, backstepping.CONTROLLER.name)

#: The built-ins in registration order, the default order of tables, legends and
#: ``--controllers all``: the paper's pair first. A list, not registrations, so that this module
#: imports nothing of the registry (:func:`wmrctl.registry.controllers` registers them).
BUILTINS = tuple(
    m.CONTROLLER
    for m in (fuzzy, backstepping, linear, pure_pursuit, lqr, integral_backstepping, mpc)
)
