"""How much a batch command will cost, estimated before it starts (memory and run-steps).

Every batch command (``montecarlo``, ``sweep``, ``bench``, ``tune``) and the bench's bootstrap
call :func:`check` with an :class:`Estimate` before any simulation: work that cannot fit in the
memory available now is refused in one line giving the estimate (:class:`BudgetError`, exit 2 on
the command line); long but feasible work prints its estimate on stderr in one line, and the
command's progress bar shows the rest.

The model counts what dominates, per run and per sample (measured on the batch engine; rough to
a factor of two, which is what a refusal needs):

* every run: its validated scenario, its cases and its rows of the result tables,
  :data:`PER_RUN_BYTES` plus :data:`PER_RUN_CONTROLLER_BYTES` per controller;
* every chunk of runs in flight (one per worker): the logged signals and the step's
  temporaries, :data:`CHUNK_SIGNALS` float64 per run and sample, and the reference on the
  whole grid (``REFERENCE_SIGNALS`` float64 per sample);
* signals a command keeps for every run (the bench and the tuning keep six for their costs);
* the bootstrap: its indices and resampled costs (:func:`bootstrap_bytes`).

Available memory is ``MemAvailable`` of ``/proc/meminfo``, else the free physical pages of
``os.sysconf``; where neither exists, nothing is refused.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

__all__ = [
    "BudgetError",
    "Estimate",
    "available_memory",
    "batch_estimate",
    "bootstrap_bytes",
    "check",
    "format_bytes",
]

#: Bytes per run of a batch: its scenario, its cases and its share of the tables.
PER_RUN_BYTES = 4096
#: Bytes per run and controller: the metrics, the statuses and the rows of runs.csv.
PER_RUN_CONTROLLER_BYTES = 2048
#: float64 per run and sample of a chunk in flight: the logged signals and the step's arrays.
CHUNK_SIGNALS = 24
#: float64 per sample of the reference and the time grid, evaluated on the whole grid.
REFERENCE_SIGNALS = 8
#: The engine's chunk of runs (:data:`wmrctl.engines.execution.DEFAULT_CHUNK_SIZE`).
CHUNK_SIZE = 1000
#: Above this many run-steps (about a minute on one core) the estimate is printed.
LONG_RUN_STEPS = 2e8
#: Above this many bytes the estimate is printed.
LARGE_BYTES = 2 * 1024**3
#: Fraction of the available memory a command may plan to use.
USABLE_FRACTION = 0.8


class BudgetError(ValueError):
    """The work cannot fit in the available memory (one line with the estimate)."""


@dataclass(frozen=True)
class Estimate:
    """What a command will cost.

    Attributes
    ----------
    what : str
        The work, e.g. ``"montecarlo: 2 controllers x 1000 runs x 6001 samples"``.
    run_steps : float
        Samples simulated, summed over runs (what the progress bars count).
    bytes : float
        Peak memory [bytes] of the command's data.
    """

    what: str
    run_steps: float
    bytes: float

    def __add__(self, other):
        return Estimate(
            f"{self.what}; {other.what}", self.run_steps + other.run_steps,
            max(self.bytes, other.bytes),
        )  # fmt: skip

    def text(self, available=None) -> str:
        """One line: the work, its run-steps and its memory (of what is available)."""
        line = f"{self.what}: " if not self.run_steps else (
            f"{self.what} = {self.run_steps:.3g} run-steps, "
        )  # fmt: skip
        line += f"about {format_bytes(self.bytes)}"
        if available is not None:
            line += f" of memory ({format_bytes(available)} available)"
        else:
            line += " of memory"
        return line


def format_bytes(n) -> str:
    """``1.5 GB``, ``3 TB`` ... (powers of 1024)."""
    n = float(n)
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1024.0 or unit == "PB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1024.0
    return f"{n:.3g} EB"  # pragma: no cover


def available_memory():
    """Bytes of memory available now, or None where the system does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def batch_estimate(what, runs, samples, controllers=1, workers=1, kept_signals=0):
    """The :class:`Estimate` of a batch of ``runs`` runs of ``samples`` samples each.

    Parameters
    ----------
    what : str
        The work, for the message.
    runs : int
        Runs per controller.
    samples : int
        Samples per run (the scenario's ``n_samples``).
    controllers : int
    workers : int
        Chunks in flight at once.
    kept_signals : int
        Signals kept for every run (float64 per run and sample), beyond the chunks.
    """
    runs, samples = float(runs), float(samples)
    chunk = min(runs, CHUNK_SIZE)
    in_flight = max(1, int(workers)) * chunk * samples * CHUNK_SIGNALS * 8.0
    kept = kept_signals * runs * samples * 8.0
    per_run = runs * (PER_RUN_BYTES + controllers * PER_RUN_CONTROLLER_BYTES)
    grid = samples * REFERENCE_SIGNALS * 8.0
    steps = controllers * runs * samples
    return Estimate(what, steps, per_run + in_flight + kept + grid)


def bootstrap_bytes(resamples, cases, controllers, families=1) -> float:
    """Peak memory of the bench's paired bootstrap [bytes].

    Per family, the indices (resamples × cases int64) and the resampled costs (resamples ×
    cases × controllers float64); across families the resampled scores, ratios and their
    geometric means (about three resamples × families × controllers float64 arrays).
    """
    b = float(resamples)
    per_family = b * cases * 8.0 * (1 + controllers)
    return per_family + 3.0 * b * families * controllers * 8.0


def check(estimate, warn=None, available=None) -> None:
    """Refuse work that cannot fit in memory; announce long or large work.

    Parameters
    ----------
    estimate : Estimate
    warn : callable, optional
        ``warn(line)`` for the announcement (the command line prints it on stderr).
    available : int, optional
        Bytes available (default :func:`available_memory`).

    Raises
    ------
    BudgetError
        When the estimate exceeds :data:`USABLE_FRACTION` of the available memory.
    """
    if available is None:
        available = available_memory()
    if available is not None and estimate.bytes > USABLE_FRACTION * available:
        raise BudgetError(
            f"{estimate.text(available)}: does not fit in memory (use fewer runs, points, "
            "resamples or samples)"
        )
    if warn is not None and (estimate.run_steps > LONG_RUN_STEPS or estimate.bytes > LARGE_BYTES):
        warn(f"wmrctl: estimate: {estimate.text(available)}")
