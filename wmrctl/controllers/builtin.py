"""The built-in controllers, which the registry registers as it registers a user's plug-in."""

from . import (
    backstepping,
    backstepping_eq9,
    fuzzy,
    fuzzy_no_ff,
    integral_backstepping,
    linear,
    lqi,
    lqr,
    mpc,
    pure_pursuit,
)

#: The paper's comparison: its proposed controller and the baseline it compares against. The
#: default set of ``wmrctl compare``, ``montecarlo`` and ``report`` (the report's claims are
#: about these two roles); every other registered controller is shown beside them on request.
PAPER_PAIR = (fuzzy.CONTROLLER.name, backstepping.CONTROLLER.name)

#: The built-ins in registration order, the default order of tables, legends and
#: ``--controllers all``: the paper's pair first. A list, not registrations, so that this module
#: imports nothing of the registry (:func:`wmrctl.registry.controllers` registers them).
#: The ablations of issue 20 (``fuzzy_no_ff``, ``backstepping_eq9``) come last.
BUILTINS = tuple(
    m.CONTROLLER
    for m in (
        fuzzy, backstepping, linear, pure_pursuit, lqr, integral_backstepping, lqi, mpc,
        fuzzy_no_ff, backstepping_eq9,
    )
)  # fmt: skip
