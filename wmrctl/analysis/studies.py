"""The four linearisation studies (``wmrctl linearize``, ``analyses/lin_*.py``, the report).

Each study computes with :mod:`wmrctl.analysis.linearize` and returns a typed result (a frozen
dataclass holding its tables and the numbers that its README paragraph quotes); none draws,
writes a file or builds text. :mod:`wmrctl.reporting.studies` turns the results into the CSV
tables, PNG figures and README (as python-control's ``timeplot`` draws what ``timeresp``
computed):

1. :func:`plant_study` (:class:`PlantStudy`): ``control.linearize`` of the continuous plant
   along the reference against the analytic Jacobian of eq. (1).
2. :func:`error_dynamics_study` (:class:`ErrorDynamicsStudy`): A(t), B(t) of eq. (5) about
   zero error along the scenario's reference and along a reference that starts from rest and
   stops (the built-in waypoints), the finite-difference check against the simulated error
   map, and the controllability rank.
3. :func:`closed_loop_study` (:class:`ClosedLoopStudy`): eigenvalues of every registered
   controller's closed loop along the reference (analytic model where the controller has one,
   else ``control.linearize`` of its block; the two are checked against each other where both
   exist), with the local natural frequency and damping.
4. :func:`sampled_data_study` (:class:`SampledDataStudy`): the ZOH closed loop's spectral
   radius against dt and a common gain factor, the dt beyond which each controller loses local
   stability, a check against the one linearisation of the sampled loop
   (:func:`wmrctl.systems.stability.sampled_error_map`, the map of the ``unstable`` run
   status, same operating point: perfect tracking by the nominal loop), and simulations on
   both sides of the boundary.

:func:`run_all` runs all four (:class:`Studies`). No controller is known here by name; a
controller's own remarks on its linearisation come from its optional ``linearization_notes``
hook.

Decisions
---------
* Points along the reference: 121 (31 with ``quick``) evenly over the run's duration.
* Gain sweep: one common factor g on the linearised controller's output, δu = g (D δe + H ζ)
  (for the paper's pair: every feedback gain, k_x, k_y, k_θ or k_v, k_w); g in 0.25 … 4
  (0.5 … 2 with ``quick``).
* Confirmation by simulation: near the boundary dt*, at dt = f·dt* for f on both sides, the
  nominal loop is run twice, from the reference pose and from 1 mm, 1 mm, 1 mrad off it (every
  coordinate, so that every mode is excited). Local stability means the two runs' posture
  errors converge: the *growth* (largest separation over the final quarter of the run divided
  by the initial separation) is < 1. Comparing two runs, rather than one
  run against zero error, measures stability of the orbit the sampled loop actually follows (at
  large dt even a stable loop keeps a tracking error from holding the command while the
  reference turns).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..controllers.guarded import guard
from ..core.trajectory import _STILL_SPEED_SQ as STILL_SPEED_SQ
from ..core.trajectory import make_reference
from ..registry import controller_names, get_controller
from ..scenario import with_overrides
from ..scenario.schema import NoDesignError
from ..systems import stability as S
from ..systems.diagram import closed_loop
from . import linearize as L
from .stability import stability_boundary

__all__ = [
    "ClosedLoopStudy",
    "ErrorDynamicsStudy",
    "LoopModes",
    "PlantStudy",
    "SampledDataStudy",
    "Studies",
    "closed_loop_study",
    "error_dynamics_study",
    "perturbation_growth",
    "plant_study",
    "run_all",
    "sampled_data_study",
    "stopping_reference",
]

#: Initial pose offset [m, m, rad] of the perturbed confirmation run: every coordinate, so that
#: every mode is excited (on a straight reference e_x decouples from e_y, e_θ).
PERTURBATION = (1e-3, 1e-3, 1e-3)
#: dt factors f (dt = f·dt*) of the confirmation runs.
CONFIRM_FACTORS = (0.7, 0.8, 0.9, 0.95, 1.05, 1.1, 1.2, 1.3)
QUICK_CONFIRM_FACTORS = (0.8, 1.2)
GAIN_SCALES = (0.25, 0.5, 1.0, 2.0, 4.0)
QUICK_GAIN_SCALES = (0.5, 1.0, 2.0)
#: The plant linearisation must match the analytic Jacobian to this [1/s, -].
PLANT_TOLERANCE = 1e-6
#: Largest sample time [s] of study 4's dt sweep: "no boundary found up to" this.
DT_SEARCH_MAX = 10.0
#: Largest number of points a controller without an analytic linearisation is studied at in
#: the dt sweeps (each point costs one control.linearize per dt).
NUMERIC_POINTS = 16


# --------------------------------------------------------------------------------------------
# The results


@dataclass(frozen=True)
class PlantStudy:
    """Study 1: the continuous plant linearised by python-control vs eq. (1)'s Jacobian.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per point along the reference (``plant_jacobian.csv``): ``time`` [s] and the
        largest absolute differences ``max_abs_dA`` (∂q̇/∂q, 1/s and m/(s·rad)), ``max_abs_dB``
        (∂q̇/∂u, SI) and ``max_abs_dBd`` (∂q̇/∂d, dimensionless).
    points : int
        Number of points along the reference.
    worst : dict of str to float
        The largest of each difference column over the points (keys as the columns), SI units.
    within_tolerance : bool
        Whether every difference is at most :data:`PLANT_TOLERANCE`: the study's verdict.
    """

    table: pd.DataFrame
    points: int
    worst: dict
    within_tolerance: bool


@dataclass(frozen=True)
class ErrorDynamicsStudy:
    """Study 2: A(t), B(t) of eq. (5), their finite-difference check and the controllability rank.

    Attributes
    ----------
    kind : str
        The scenario's reference kind.
    main : pandas.DataFrame
        The table along the scenario's reference (columns of
        :func:`wmrctl.analysis.linearize.error_dynamics_table`: ``time`` [s], ``v_ref`` [m/s],
        ``w_ref`` [rad/s], singular values ``sv_1`` … ``sv_3`` (SI), ``rank``, ...).
    stop : pandas.DataFrame
        The same along the stopping waypoint reference (:func:`stopping_reference`).
    min_rank_main : int
        Smallest Kalman rank of [B AB A²B] along the scenario's reference.
    min_sv_main : float
        Its smallest third singular value (SI units).
    stop_points, stop_dropped, stop_still : int
        Points of the stopping reference; those of rank below 3; those where it stands still.
    drop_exactly_where_still : bool
        Whether the rank drops exactly where the reference stands still: the study's verdict.
    stop_time : float
        When the stopping reference stops [s].
    stop_direction : list of float or None
        Largest |components| (e_x, e_y, e_θ) of the direction lost where the rank drops; None
        if it never drops.
    fd_worst_A, fd_worst_B : float
        Largest difference of A and B from the finite-difference linearisation (SI units).
    """

    kind: str
    main: pd.DataFrame
    stop: pd.DataFrame
    min_rank_main: int
    min_sv_main: float
    stop_points: int
    stop_dropped: int
    stop_still: int
    drop_exactly_where_still: bool
    stop_time: float
    stop_direction: list | None
    fd_worst_A: float
    fd_worst_B: float

    @property
    def table(self) -> pd.DataFrame:
        """Both tables, one after the other (``error_dynamics.csv``)."""
        return pd.concat([self.main, self.stop], ignore_index=True)


@dataclass(frozen=True)
class LoopModes:
    """Study 3's findings for one controller's continuous closed loop about zero error.

    Attributes
    ----------
    label : str
        The controller's registered label (raw text).
    model : str
        ``"analytic"`` (its declared linearisation) or ``"control.linearize"``.
    max_real : float
        Largest real part of an eigenvalue over the points [1/s].
    dominant_wn : tuple of float
        Range (min, max) of the dominant mode's natural frequency [rad/s].
    dominant_zeta : tuple of float
        Range (min, max) of the dominant mode's damping ratio [–].
    min_zeta : float
        Smallest damping ratio of any mode [–].
    wn : tuple of float
        Range of every mode's natural frequency [rad/s].
    states : list of str
        Names of the loop's error and controller states.
    notes : dict
        The controller's own remarks (``linearization_notes``), keyed by section.
    equilibrium_residual : float
        Largest |command − (v_r, w_r)| at perfect tracking [m/s, rad/s].
    """

    label: str
    model: str
    max_real: float
    dominant_wn: tuple
    dominant_zeta: tuple
    min_zeta: float
    wn: tuple
    states: list
    notes: dict
    equilibrium_residual: float


@dataclass(frozen=True)
class ClosedLoopStudy:
    """Study 3: eigenvalues, natural frequency and damping of every linearised closed loop.

    Attributes
    ----------
    kind : str
        The scenario's reference kind.
    table : pandas.DataFrame
        One row per controller, point and mode (``closed_loop_eigenvalues.csv``):
        ``controller, time`` [s], ``v_ref`` [m/s], ``w_ref`` [rad/s], ``mode, real`` [1/s],
        ``imag`` [rad/s], ``wn`` [rad/s], ``zeta`` [–].
    controllers : dict of str to LoopModes
        Every controller with a loop, in study order.
    ct_check : dict of str to float
        Largest distance from an eigenvalue of the analytic sampled model at the scenario's dt
        to the nearest of the numeric one [–]; NaN without an analytic model.
    no_design : dict of str to str
        Controllers with no design at the scenario's dt, and why.
    """

    kind: str
    table: pd.DataFrame
    controllers: dict
    ct_check: dict
    no_design: dict = field(default_factory=dict)

    @property
    def modes(self) -> pd.DataFrame:
        """One row per controller with a loop (``closed_loop_modes.csv``)."""
        return pd.DataFrame(
            [
                {
                    "controller": c, "states": " ".join(s.states), "max_real_eig": s.max_real,
                    "dominant_wn_min": s.dominant_wn[0], "dominant_wn_max": s.dominant_wn[1],
                    "dominant_zeta_min": s.dominant_zeta[0],
                    "dominant_zeta_max": s.dominant_zeta[1], "min_zeta_all_modes": s.min_zeta,
                    "model": s.model, "max_eig_analytic_minus_ct_linearize": self.ct_check[c],
                    "command_residual_at_perfect_tracking": s.equilibrium_residual,
                }
                for c, s in self.controllers.items()
            ]
        )  # fmt: skip


@dataclass(frozen=True)
class SampledDataStudy:
    """Study 4: local stability of the sampled loops against dt and the gains.

    Attributes
    ----------
    kind : str
        The scenario's reference kind.
    names : list of str
        The controllers studied, in order.
    dt : float
        The scenario's sample time [s].
    dt_max : float
        Largest sample time of the sweep [s].
    rho : pandas.DataFrame
        ``controller, gain_scale`` [–], ``dt`` [s], ``rho_max`` [–] of the ZOH model
        (``sampled_rho.csv``); NaN where there is no design.
    bounds : pandas.DataFrame
        ``controller, gain_scale, dt_star`` [s] of the ZOH model (``sampled_boundary.csv``).
    loop_check : pandas.DataFrame
        ``controller, dt, time`` [s], ``rho_loop, rho_zoh, abs_diff`` [–]: the one
        linearisation of the sampled loop against the ZOH model (``sampled_loop_check.csv``).
    confirm : pandas.DataFrame
        The simulations near dt* (``sampled_confirmation.csv``): ``controller, factor, dt``
        [s], ``predicted, growth`` [–], ``observed, agrees``, and the two runs' statuses.
    traces : list of tuple
        ``(controller, factor, time [s], separation [m, rad])`` of every confirmation run.
    boundary : dict of str to float
        dt* [s] of the one sampled-loop map (NaN: none found).
    boundary_missing : dict of str to str
        Where a missing dt* was searched (plain text), for each controller without one.
    boundary_zoh : dict of str to float
        dt* [s] of the ZOH model.
    rho_at_dt, rho_zoh_at_dt : dict of str to float
        ρ_max at the scenario's dt of the loop map and of the ZOH model [–].
    notes : dict of str to dict
        Each controller's own remarks (``linearization_notes``).
    no_design : dict of str to dict
        ``{controller: {dt [s]: message}}``: the dt at which it has no design (findings).
    loop_check_worst, loop_check_worst_small_dt : float
        Largest ``abs_diff`` of ``loop_check`` overall and at the scenario's dt [–].
    """

    kind: str
    names: list
    dt: float
    dt_max: float
    rho: pd.DataFrame
    bounds: pd.DataFrame
    loop_check: pd.DataFrame
    confirm: pd.DataFrame
    traces: list
    boundary: dict
    boundary_missing: dict
    boundary_zoh: dict
    rho_at_dt: dict
    rho_zoh_at_dt: dict
    notes: dict
    no_design: dict
    loop_check_worst: float
    loop_check_worst_small_dt: float


@dataclass(frozen=True)
class Studies:
    """The four studies of one scenario (:func:`run_all`).

    Attributes
    ----------
    scenario_name : str
        The scenario's name (raw text).
    plant : PlantStudy
    error_dynamics : ErrorDynamicsStudy
    closed_loop : ClosedLoopStudy
    sampled : SampledDataStudy
    """

    scenario_name: str
    plant: PlantStudy
    error_dynamics: ErrorDynamicsStudy
    closed_loop: ClosedLoopStudy
    sampled: SampledDataStudy


# --------------------------------------------------------------------------------------------
# Helpers


def _points(scenario, quick):
    return np.linspace(0.0, scenario.simulation.duration, 31 if quick else 121)


def _specs(controllers):
    """The controllers studied: the given names (each checked) or every registered one."""
    names = controller_names() if controllers is None else controllers
    return [get_controller(c) for c in names]


def _sweep_points(spec, times):
    if spec.analysis.linearization is not None or times.size <= NUMERIC_POINTS:
        return times
    return times[np.linspace(0, times.size - 1, NUMERIC_POINTS).round().astype(int)]


def _notes(spec, scenario, times):
    """The controller's own remarks on its linearisation (``spec.analysis.notes``)."""
    if spec.analysis.notes is None:
        return {}
    r = L.reference_of(scenario)(times)
    _, g = L._gains(spec, scenario, None)
    setup = L._setup(spec, scenario, scenario.simulation.dt)
    v = np.broadcast_to(r.v, times.shape)
    w = np.broadcast_to(r.w, times.shape)
    return dict(guard(spec, "linearization_notes", spec.analysis.notes, g, setup, v, w))


def _nanmin(a):
    a = np.asarray(a, dtype=float)
    return float(np.nanmin(a)) if np.isfinite(a).any() else float("nan")


def _nanmax(a):
    a = np.asarray(a, dtype=float)
    return float(np.nanmax(a)) if np.isfinite(a).any() else float("nan")


# --------------------------------------------------------------------------------------------
# 1. Plant


def plant_study(scenario, quick=False) -> PlantStudy:
    """Study 1: the continuous plant linearised by python-control vs eq. (1)'s Jacobian.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    quick : bool
        13 points along the reference instead of 25.

    Returns
    -------
    PlantStudy
    """
    times = np.linspace(0.0, scenario.simulation.duration, 13 if quick else 25)
    table = L.plant_linearization(scenario, times)
    worst = {c: float(table[c].max()) for c in ("max_abs_dA", "max_abs_dB", "max_abs_dBd")}
    return PlantStudy(
        table=table,
        points=len(table),
        worst=worst,
        within_tolerance=max(worst.values()) <= PLANT_TOLERANCE,
    )


# --------------------------------------------------------------------------------------------
# 2. Error dynamics


def stopping_reference(scenario):
    """A reference that starts from rest and stops: the built-in waypoints, 5 s past the stop."""
    stop = with_overrides(scenario, {"reference": {"kind": "waypoints"}})
    ref = make_reference(stop.reference, 1.0)
    horizon = ref.end_time + 5.0
    return make_reference(stop.reference, horizon), horizon


def error_dynamics_study(scenario, quick=False) -> ErrorDynamicsStudy:
    """Study 2: A(t), B(t) of eq. (5), their FD check and the controllability rank.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    quick : bool
        31 points per reference instead of 121, one finite-difference step size instead of 4.

    Returns
    -------
    ErrorDynamicsStudy
    """
    n = 31 if quick else 121
    substeps = scenario.simulation.substeps
    ref = L.reference_of(scenario)
    main = L.error_dynamics_table(
        ref, _points(scenario, quick), scenario.reference.kind, substeps, 1 if quick else 4
    )
    stop_ref, horizon = stopping_reference(scenario)
    # Include the instants where the waypoint reference starts (t = 0) and stops exactly.
    t_stop = np.union1d(np.linspace(0.0, horizon, n), [stop_ref.end_time])
    stop = L.error_dynamics_table(
        stop_ref, t_stop, "waypoints (stops)", substeps, 1 if quick else 4
    )
    table = pd.concat([main, stop], ignore_index=True)
    # "Stands still" as the reference defines it (below its speed threshold w_r is set to 0).
    still = (stop["v_ref"] ** 2 <= STILL_SPEED_SQ) & (stop["w_ref"] == 0)
    dropped = stop["rank"] < 3
    return ErrorDynamicsStudy(
        kind=scenario.reference.kind,
        main=main,
        stop=stop,
        min_rank_main=int(main["rank"].min()),
        min_sv_main=float(main["sv_3"].min()),
        stop_points=int(len(stop)),
        stop_dropped=int(dropped.sum()),
        stop_still=int(still.sum()),
        drop_exactly_where_still=bool((dropped == still).all()),
        stop_time=float(stop_ref.end_time),
        stop_direction=stop.loc[dropped, ["dir_e_x", "dir_e_y", "dir_e_theta"]].abs().max().tolist()
        if dropped.any()
        else None,
        fd_worst_A=float(np.nanmax(table["fd_max_abs_dA"])),
        fd_worst_B=float(np.nanmax(table["fd_max_abs_dB"])),
    )


# --------------------------------------------------------------------------------------------
# 3. Closed loops, continuous


def closed_loop_study(scenario, quick=False, controllers=None) -> ClosedLoopStudy:
    """Study 3: eigenvalues, natural frequency and damping of every linearised closed loop.

    A controller with an analytic linearisation is checked against ``control.linearize`` of
    its own block (:func:`wmrctl.analysis.linearize.numeric_linearization`): the largest
    distance from an eigenvalue of the analytic sampled model Φ at the scenario's dt to the
    nearest of the numeric one, over the points.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    quick : bool
        31 points along the reference instead of 121.
    controllers : sequence of str, optional
        Registered names (default every registered controller).

    Returns
    -------
    ClosedLoopStudy
    """
    times = _points(scenario, quick)
    r = L.reference_of(scenario)(times)
    v_ref, w_ref = np.broadcast_to(r.v, times.shape), np.broadcast_to(r.w, times.shape)
    dt = scenario.simulation.dt
    specs = _specs(controllers)
    rows, summary, checks, no_design = [], {}, {}, {}
    for spec in specs:
        c = spec.name
        try:
            M = L.closed_loop_matrix(scenario, c, times)
            if spec.analysis.linearization is not None:
                Pa = L.sampled_closed_loop(scenario, c, times, dt)
                Pn = L.sampled_closed_loop(scenario, c, times, dt, numeric=True)
                checks[c] = max(L.match_eigenvalues(a, n) for a, n in zip(Pa, Pn, strict=True))
            else:
                checks[c] = float("nan")
            residual = L.equilibrium_residual(scenario, c, times)
        except NoDesignError as exc:
            # No design at the scenario's dt (e.g. no stabilising LQR): a finding, said in the
            # text; the controller has no loop to linearise here.
            no_design[c] = str(exc)
            continue
        lam = L.sorted_eigenvalues(M)
        wn, zeta = L.modes(lam)
        for j in range(lam.shape[1]):
            rows.append(
                pd.DataFrame(
                    {
                        "controller": c, "time": times, "v_ref": v_ref, "w_ref": w_ref, "mode": j,
                        "real": lam[:, j].real, "imag": lam[:, j].imag, "wn": wn[:, j],
                        "zeta": zeta[:, j],
                    }
                )
            )  # fmt: skip
        dom = np.argmax(lam.real, axis=1)
        pick = np.arange(times.size)
        with np.errstate(all="ignore"):
            summary[c] = LoopModes(
                label=spec.label,
                model="analytic"
                if spec.analysis.linearization is not None
                else "control.linearize",
                max_real=float(lam.real.max()),
                dominant_wn=(float(wn[pick, dom].min()), float(wn[pick, dom].max())),
                dominant_zeta=(_nanmin(zeta[pick, dom]), _nanmax(zeta[pick, dom])),
                min_zeta=_nanmin(zeta),
                wn=(float(wn.min()), float(wn.max())),
                states=L.state_labels(c, scenario),
                notes=_notes(spec, scenario, times),
                equilibrium_residual=residual,
            )
    columns = ["controller", "time", "v_ref", "w_ref", "mode", "real", "imag", "wn", "zeta"]
    table = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=columns)
    return ClosedLoopStudy(
        kind=scenario.reference.kind,
        table=table,
        controllers=summary,
        ct_check=checks,
        no_design=no_design,
    )


# --------------------------------------------------------------------------------------------
# 4. Sampled data


def _confirm_scenario(scenario, dt, offset):
    """The nominal loop at sample time dt, starting ``offset`` (3,) from the reference pose."""
    r0 = make_reference(scenario.reference, scenario.simulation.duration)(0.0)
    n = max(8, round(scenario.simulation.duration / dt))
    return with_overrides(
        L.nominal(scenario),
        {
            "simulation.dt": dt,
            "simulation.duration": n * dt,
            "simulation.initial_pose": [
                float(r0.x) + offset[0],
                float(r0.y) + offset[1],
                float(r0.theta) + offset[2],
            ],
        },
    )


def perturbation_growth(scenario, controller, dt, engine="interconnect"):
    """Growth of a small initial perturbation of the sampled nominal loop at sample time dt.

    Returns
    -------
    growth : float
        Largest separation of the two runs' posture errors over the final quarter of the run,
        divided by their initial separation (:data:`PERTURBATION`; inf if a run diverged).
    time : numpy.ndarray
    separation : numpy.ndarray
        |e_perturbed − e_on_reference| at every sample [m, rad combined].
    statuses : tuple of str
    """
    from ..engines.checks import shared_verdicts
    from ..engines.simulate import simulate

    # The two runs are one loop from two initial poses: its stability check is computed once.
    with shared_verdicts():
        runs = [
            simulate(_confirm_scenario(scenario, dt, off), controller, engine=engine)
            for off in ((0.0, 0.0, 0.0), PERTURBATION)
        ]
    e = [r.timeseries[["e_x", "e_y", "e_theta"]].to_numpy() for r in runs]
    sep = np.linalg.norm(e[1] - e[0], axis=1)
    t = runs[0].timeseries["time"].to_numpy()
    final = t >= t[-1] - 0.25 * (t[-1] - t[0])
    diverged = any(r.status == "diverged" for r in runs) or not np.all(np.isfinite(sep[final]))
    growth = float("inf") if diverged else float(np.max(sep[final]) / sep[0])
    return growth, t, sep, tuple(r.status for r in runs)


def _loop_boundary(scenario, controller, times, dt_zoh):
    """dt* of the one sampled-loop map, searched around the ZOH model's ``dt_zoh``.

    The map is evaluated at :data:`NUMERIC_POINTS` of the study's points spread over the run
    plus those of extreme v_r, |w_r|, among the points at least one (largest searched) sample
    from the start and two from the end of the run.
    """
    if not np.isfinite(dt_zoh):
        return float("nan")
    for lo, hi in ((0.8, 1.25), (0.5, 2.0)):
        lo, hi = lo * dt_zoh, hi * dt_zoh
        end = scenario.simulation.duration
        inner = times[(times >= hi) & (times <= end - 2 * hi)]
        if inner.size == 0:
            return float("nan")
        if inner.size > NUMERIC_POINTS:
            # Spread, plus the points of extreme v_r, |w_r| (where the boundary usually is).
            r = L.reference_of(scenario)(inner)
            v = np.abs(np.broadcast_to(r.v, inner.shape))
            w = np.abs(np.broadcast_to(r.w, inner.shape))
            pick = np.linspace(0, inner.size - 1, NUMERIC_POINTS).round().astype(int)
            extremes = [np.argmax(v), np.argmin(v), np.argmax(w), np.argmax(v * w)]
            inner = inner[np.unique(np.concatenate([pick, extremes]))]
        dt_star = stability_boundary(scenario, controller, inner, lo, hi)
        if np.isfinite(dt_star):
            return dt_star
    return float("nan")


def sampled_data_study(scenario, quick=False, engine="interconnect", controllers=None):
    """Study 4: local stability of the sampled loops against dt and the gains.

    The dt sweep uses the frozen-time ZOH model
    (:func:`wmrctl.analysis.linearize.sampled_closed_loop`, analytic or numeric controller
    model; at most :data:`NUMERIC_POINTS` points for a numeric one) and gives the gain-sweep
    boundaries and a first dt*. The boundary dt* reported (``boundary``) and ρ at the
    scenario's dt are those of the one linearisation of the sampled loop
    (:func:`wmrctl.analysis.stability.stability_boundary`, searched around the ZOH dt*;
    :func:`wmrctl.systems.stability.sampled_stability`, the number behind the ``unstable`` run
    status); the ZOH dt* is ``boundary_zoh``, and the ZOH model is checked against the loop map
    at the scenario's dt and at 0.8·dt*.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    quick : bool
        Coarser grids (31 points, 25 dt, 3 gain factors, 2 confirmation factors).
    engine : {"interconnect", "direct"}
        Engine of the confirmation runs.
    controllers : sequence of str, optional
        Registered names (default every registered controller).

    Returns
    -------
    SampledDataStudy
    """
    times = _points(scenario, quick)
    reference = L.reference_of(scenario)
    dt0 = scenario.simulation.dt
    grid = np.geomspace(min(0.005, dt0), DT_SEARCH_MAX, 25 if quick else 90)
    scales = QUICK_GAIN_SCALES if quick else GAIN_SCALES
    specs = _specs(controllers)
    rho_rows, bound_rows = [], []
    boundary, boundary_zoh, at_dt, at_dt_zoh, notes = {}, {}, {}, {}, {}
    # {controller: {dt: message}}: the dt at which it has no design (e.g. no stabilising LQR),
    # findings about those dt; their ρ is NaN and they are on neither side of a boundary.
    no_design = {}
    for spec in specs:
        c = spec.name
        pts = _sweep_points(spec, times)
        for g in scales:
            dt_star, rho = L.stability_boundary(scenario, c, pts, grid, g, reference)
            rho_rows.append(
                pd.DataFrame({"controller": c, "gain_scale": g, "dt": grid, "rho_max": rho})
            )
            bound_rows.append({"controller": c, "gain_scale": g, "dt_star": dt_star})
            if g == 1.0:
                boundary[c] = dt_star
                no_design[c] = L.design_failures(scenario, c, pts, grid[np.isnan(rho)])
        boundary_zoh[c] = boundary[c]
        boundary[c] = _loop_boundary(scenario, c, times, boundary_zoh[c])
        at_dt_zoh[c] = float(np.max(L.rho_along(scenario, c, pts, dt0, 1.0, reference)))
        try:
            stab = S.sampled_stability(scenario, c)
            at_dt[c] = stab.worst[1] if stab is not None else float("nan")
            notes[c] = _notes(spec, scenario, times)
        except NoDesignError as exc:
            at_dt[c] = float("nan")
            notes[c] = {}
            no_design[c][float(dt0)] = str(exc)
    rho_table = pd.concat(rho_rows, ignore_index=True)
    bounds = pd.DataFrame(bound_rows)

    # The one linearisation of the sampled loop against the ZOH model, same operating point.
    check_rows = []
    check_times = times[:: max(1, times.size // (6 if quick else 12))]
    for spec in specs:
        c = spec.name
        for dt in (dt0, 0.8 * boundary[c]) if np.isfinite(boundary[c]) else (dt0,):
            n = max(2, round(scenario.simulation.duration / dt))
            sc = with_overrides(
                S.nominal(scenario), {"simulation.dt": dt, "simulation.duration": dt * n}
            )
            try:
                # The loop's first-use check runs the law once: no design there is a finding.
                loop = closed_loop(sc, c)
            except NoDesignError as exc:
                no_design[c][float(dt)] = str(exc)
                continue
            ref_sc = L.reference_of(sc)
            for t in check_times:
                k = int(round(t / dt))
                if not 1 <= k < sc.n_samples - 1:
                    continue
                try:
                    rho_loop = S.spectral_radius(S.sampled_error_map(sc, c, k, loop=loop,
                                                                     reference=ref_sc))  # fmt: skip
                except NoDesignError as exc:
                    no_design[c][float(dt)] = str(exc)
                    break
                rho_zoh = float(L.rho_along(scenario, c, [k * dt], dt, 1.0, reference)[0])
                check_rows.append(
                    {"controller": c, "dt": dt, "time": k * dt, "rho_loop": rho_loop,
                     "rho_zoh": rho_zoh, "abs_diff": abs(rho_loop - rho_zoh)}
                )  # fmt: skip
    check = pd.DataFrame(check_rows, columns=["controller", "dt", "time", "rho_loop", "rho_zoh",
                                              "abs_diff"])  # fmt: skip

    # Simulations on both sides of the boundary.
    factors = QUICK_CONFIRM_FACTORS if quick else CONFIRM_FACTORS
    confirm_rows, traces = [], []
    for spec in specs:
        c = spec.name
        if not np.isfinite(boundary[c]):
            continue
        for f in factors:
            dt = f * boundary[c]
            try:
                growth, t, sep, statuses = perturbation_growth(scenario, c, dt, engine)
            except NoDesignError as exc:
                no_design[c][float(dt)] = str(exc)
                continue
            predicted = "stable" if f < 1 else "unstable"
            observed = "stable" if growth < 1 else "unstable"
            confirm_rows.append(
                {"controller": c, "factor": f, "dt": dt, "predicted": predicted,
                 "growth": growth, "observed": observed, "agrees": predicted == observed,
                 "status_on_reference": statuses[0], "status_perturbed": statuses[1]}
            )  # fmt: skip
            traces.append((c, f, t, sep))
    confirm = pd.DataFrame(
        confirm_rows,
        columns=["controller", "factor", "dt", "predicted", "growth", "observed", "agrees",
                 "status_on_reference", "status_perturbed"],
    )  # fmt: skip

    small = check.loc[check["dt"] == dt0, "abs_diff"]
    return SampledDataStudy(
        kind=scenario.reference.kind,
        names=[spec.name for spec in specs],
        dt=dt0,
        dt_max=float(grid[-1]),
        rho=rho_table,
        bounds=bounds,
        loop_check=check,
        confirm=confirm,
        traces=traces,
        boundary=boundary,
        boundary_missing={
            c: _missing_boundary(boundary_zoh[c], float(grid[-1]), scenario)
            for c in boundary
            if not np.isfinite(boundary[c])
        },
        boundary_zoh=boundary_zoh,
        rho_at_dt=at_dt,
        rho_zoh_at_dt=at_dt_zoh,
        notes=notes,
        no_design={c: dict(sorted(d.items())) for c, d in no_design.items() if d},
        loop_check_worst=float(check["abs_diff"].max()) if len(check) else float("nan"),
        loop_check_worst_small_dt=float(small.max()) if len(small) else float("nan"),
    )


def _missing_boundary(dt_zoh, dt_max, scenario):
    """Why the loop map's dt* is missing, for text: where it was searched and found none."""
    if not np.isfinite(dt_zoh):
        return f"no boundary found up to {dt_max:.4g} s"
    text = f"no boundary found within 0.5–2 × the ZOH model's dt* = {dt_zoh:.4g} s"
    if scenario.simulation.duration < 6.0 * dt_zoh:
        # _loop_boundary needs points one searched sample from the start, two from the end.
        text += f" (the {scenario.simulation.duration:g} s run is short for that search)"
    return text


# --------------------------------------------------------------------------------------------
# All four


def run_all(scenario, quick=False, engine="interconnect", progress=None, controllers=None):
    """Run the four studies of ``scenario``; nothing is drawn or written.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    quick : bool
        Coarse grids (for tests; :mod:`wmrctl.reporting.studies` still writes every file).
    engine : {"interconnect", "direct"}
        Engine of study 4's confirmation runs.
    progress : callable, optional
        ``progress(message)`` before each study.
    controllers : sequence of str, optional
        The names studied in studies 3 and 4 (default every registered one).

    Returns
    -------
    Studies
    """
    say = progress or (lambda msg: None)
    say("study 1: plant")
    plant = plant_study(scenario, quick)
    say("study 2: error dynamics")
    errors = error_dynamics_study(scenario, quick)
    say("study 3: closed loops")
    loops = closed_loop_study(scenario, quick, controllers)
    say("study 4: sampled data")
    sampled = sampled_data_study(scenario, quick, engine, controllers)
    return Studies(
        scenario_name=scenario.name,
        plant=plant,
        error_dynamics=errors,
        closed_loop=loops,
        sampled=sampled,
    )
