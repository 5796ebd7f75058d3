"""Registers the built-in controllers, exactly as a user's plug-in registers itself."""

from ..registry import register_controller
from . import backstepping, fuzzy, integral_backstepping, linear, lqr, pure_pursuit

#: The paper's comparison: its proposed controller and the baseline it compares against. The
#: default set of ``wmrctl compare``, ``montecarlo`` and ``report`` (the report's claims are
#: about these two roles); every other registered controller is shown beside them on request.
PAPER_PAIR = (fuzzy.CONTROLLER.name, backstepping.CONTROLLER.name)

# Registration order is the default order of tables, legends and `--controllers all`: the
# paper's pair first.
for _module in (fuzzy, backstepping, linear, pure_pursuit, lqr, integral_backstepping):
    register_controller(_module.CONTROLLER)
