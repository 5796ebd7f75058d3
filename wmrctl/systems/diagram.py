"""The closed loop of the paper's Fig. 3, assembled with ``control.interconnect``.

Proposed controller::

    reference ─┬──────────────────────────► feedforward (eq. 9) ──v_ff,w_ff──┐
               └► error (eq. 4) ─e─┬────────► fuzzy feedback (10-11) ─v_fb,w_fb┴► sum (eq. 8)
                     ▲             └─e_theta─► feedforward                        │ v_cmd,w_cmd
                     │                                                            ▼
                     └───────── x, y, theta ◄── plant (eq. 1) ◄──── v, w ──── limiter

Any other controller replaces feedforward + fuzzy + sum by its own blocks (one block generated from
its law, unless it declares its own split) with the same ``v_cmd, w_cmd``.
Blocks are connected by signal name only, as in a Drake diagram: no block reaches into another.

With a pose sensor (``[sensor] kind = "noise"``) one block more sits between the plant and the
rest, and the loop's logged pose and error stay the true ones::

    plant ─x_true,y_true,theta_true─┬─► sensor (+ n_k) ─x,y,theta─► error, controller (as above)
                                    └─► tracking_error ─e_x_true,e_y_true,e_theta_true

The plant's outputs are renamed ``x_true, y_true, theta_true``; the sensor block outputs the
measured pose under the names the blocks of Fig. 3 read (``x, y, theta``), so no controller block
changes; the loop's outputs ``x, y, theta, e_x, e_y, e_theta`` are taken from the true signals.
Without a sensor the diagram is exactly the one above.

With an actuator (``[actuator] kind = "first_order"``) one block more sits between the limiter
and the plant::

    limiter ─v,w─► actuator (lag, rate limit) ─v_applied,w_applied─► plant
        └───────────── v, w (held over the sample) ────────────────►┘

The plant reads the actuator's output at the sample and the held command sent, and integrates
the applied command's course within the sample (:func:`wmrctl.core.actuator.actuated_step`,
the same function as the direct loop's); ``v, w`` stay the command sent and the loop logs
``v_applied, w_applied`` as well. The actuator's initial state is the reference's
``v_r(0), w_r(0)``. Without an actuator the diagram is exactly the one above.
"""

from __future__ import annotations

import control as ct
import numpy as np

from ..controllers.binding import bind
from ..controllers.guarded import call_initial_state
from ..controllers.step import is_actuated, loop_signals
from ..core.disturbance import make_disturbance
from ..core.sensor import SENSOR_SIGNALS, make_sensor
from ..registry import PluginError, check_controller
from . import blocks
from .compat import as_closed_loop, system_name

__all__ = [
    "check_controller", "closed_loop", "controller_blocks", "initial_state", "loop_blocks",
]  # fmt: skip


def controller_blocks(spec, params, setup, dt):
    """The controller's python-control blocks: its own split, or one generated block."""
    own = {k: params[k] for k in spec.param_names}
    if spec.blocks is not None:
        sys_list = list(spec.blocks(spec, own, setup, dt))
    else:
        sys_list = [blocks.controller_block(spec, own, setup, dt)]
    states = [s for b in sys_list for s in b.state_labels]
    if dt and sorted(states) != sorted(spec.states):
        raise PluginError(
            f"controller {spec.name!r}: its blocks' states {states} are not its states "
            f"{list(spec.states)}"
        )
    return sys_list


def loop_blocks(scenario, controller, params=None, *, binding=None):
    """The blocks of Fig. 3 for ``controller``, in causal order, and their initial states.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str or wmrctl.controllers.Controller
    params : dict, optional
        Block-parameter overrides (the blocks' default parameters).
    binding : wmrctl.controllers.binding.Binding, optional
        ``bind(scenario, controller, params)`` when the caller has built it.

    Returns
    -------
    blocks : list of control.NonlinearIOSystem
    initial : dict
        Block name -> initial state vector.
    """
    b = bind(scenario, controller, params) if binding is None else binding
    spec, reference = b.spec, b.reference
    sim = scenario.simulation
    dt = sim.dt
    base = dict(b.params)
    source = make_disturbance(scenario.disturbance)
    q0 = np.asarray(sim.initial_pose, dtype=float)
    actuated = is_actuated(scenario)
    if scenario.plant.model == "mujoco":
        # The MuJoCo robot (optional extra): its state is MuJoCo's physics state, and the
        # controller's first measured pose is the one the plant reports.
        from .mujoco_plant import MujocoPlant

        mujoco = MujocoPlant(scenario)
        plant = mujoco.block(base, source, actuated=actuated)
        plant_x0 = mujoco.initial_state(q0)
        q0 = mujoco.output(plant_x0)
    else:
        plant = blocks.plant_block(base, source, dt, sim.substeps, actuated=actuated)
        plant_x0 = q0
    # Causal order (sources first) lets python-control's fixed-point pass settle quickly.
    sys_list = [
        blocks.reference_block(reference, dt, times=scenario.times),
        blocks.disturbance_block(source, dt),
        plant,
    ]
    noise = make_sensor(scenario.sensor, dt)
    if noise is not None:
        true_pose, true_error = SENSOR_SIGNALS[:3], SENSOR_SIGNALS[3:]
        plant.set_outputs(list(true_pose))  # a block of this loop's own: renamed, not shared
        sys_list.append(blocks.sensor_block(noise, dt))
        sys_list.append(blocks.error_block(dt, "tracking_error", true_pose, true_error))
        # The controller only ever sees measured poses, its first one included.
        q0 = q0 + noise.at(0)
    sys_list.append(blocks.error_block(dt))
    initial = {"plant": plant_x0}
    ctrl_blocks = controller_blocks(spec, base, b.setup, dt)
    z0 = call_initial_state(spec, q0, b.config)
    index = {name: i for i, name in enumerate(spec.states)}
    for b in ctrl_blocks:
        if b.nstates:
            # A block's state names are the controller's (python-control prefixes the block).
            names = [label for label in b.state_labels]
            initial[b.name] = np.array([z0[index[n]] for n in names])
    sys_list += ctrl_blocks
    sys_list.append(blocks.limiter_block(base, dt))
    if actuated:
        sys_list.append(blocks.actuator_block(base, dt, sim.substeps))
        # The applied command at t = 0: the reference's (wmrctl.core.actuator), evaluated on
        # the grid as the direct loop evaluates it.
        ref = reference(scenario.times)
        initial["actuator"] = np.array([ref.v[0], ref.w[0]], dtype=float)
    return sys_list, initial


def closed_loop(scenario, controller="fuzzy", *, binding=None):
    """The interconnected closed loop of Fig. 3 for one controller.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        The scenario (see :func:`wmrctl.load_scenario`).
    controller : str
        A registered controller (:func:`wmrctl.controller_names`), e.g. ``"fuzzy"`` (the paper's
        feed-forward + fuzzy feedback) or ``"backstepping"``.
    binding : wmrctl.controllers.binding.Binding, optional
        ``bind(scenario, controller)`` when the caller has built it (its reference and setup
        are used, not built again; its overrides are the blocks' default parameters).

    Returns
    -------
    control.InterconnectedSystem
        A discrete-time system (sample time ``scenario.simulation.dt``) with no inputs whose
        outputs are the named signals of :data:`wmrctl.controllers.step.COMMON_SIGNALS` plus
        the controller's own (``v_ff, w_ff, v_fb, w_fb`` for the fuzzy controller); with a
        ``[sensor]``, ``x, y, theta`` and ``e_x, e_y, e_theta`` are the true pose and error
        while the controller reads the measured ones. Its initial state is
        :func:`initial_state`. ``print(loop)`` or ``control.connection_table(loop,
        show_names=True)`` shows the wiring.
    """
    b = bind(scenario, controller) if binding is None else binding
    spec = b.spec
    sys_list, _ = loop_blocks(scenario, spec, binding=b)
    outputs = loop_signals(spec, actuated=is_actuated(scenario))
    # With a sensor, the logged pose and posture error are the true ones (module docstring).
    true = dict(zip(("x", "y", "theta", "e_x", "e_y", "e_theta"), SENSOR_SIGNALS, strict=True))
    sensed = any(b.name == "sensor" for b in sys_list)
    loop = ct.interconnect(
        sys_list,
        inplist=[],
        outlist=[true.get(n, n) for n in outputs] if sensed else outputs,
        outputs=outputs,
        dt=scenario.simulation.dt,
        name=system_name(f"{scenario.name}-{spec.name}"),
    )
    loop = as_closed_loop(loop)
    return loop


def initial_state(scenario, controller, loop=None, *, binding=None):
    """Initial state vector of :func:`~wmrctl.systems.diagram.closed_loop`, in its state order.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Gives the robot's initial pose and the controller's initial state.
    controller : str
        A registered controller (:func:`wmrctl.controller_names`).
    loop : control.InterconnectedSystem, optional
        ``closed_loop(scenario, controller)`` when the caller has built it.
    binding : wmrctl.controllers.binding.Binding, optional
        As for :func:`closed_loop`.

    Returns
    -------
    numpy.ndarray, shape (n_states,)
        Each block's initial state (zeros where it has none), in the order of the loop's
        subsystems.
    """
    sys_list, initial = loop_blocks(scenario, controller, binding=binding)
    order = loop.syslist if loop is not None else sys_list
    parts = [np.asarray(initial.get(s.name, np.zeros(s.nstates)), float) for s in order]
    return np.concatenate([p.reshape(-1) for p in parts]) if parts else np.zeros(0)
