"""Deterministic disturbance sources d(t) of eq. (1).

A disturbance is an additive world-frame velocity
``d(t) = (d_x [m/s], d_y [m/s], d_theta [rad/s])``.
Every source is a *deterministic function of time*: python-control re-evaluates block outputs
several times per step, and the plant integrator evaluates ``d`` at its substep times, so a source
that drew fresh random numbers per call would give a different signal at each evaluation. The
"noise" source therefore draws its random frequencies and phases once, from its seed, and is a
sum of sinusoids afterwards (band-limited by construction).

Each source broadcasts: its parameters may carry leading run axes (shape ``(N, 3)``), and
``source(t)`` returns shape ``t.shape + amplitude.shape``: time axes first, then run axes, then
the three channels. With plain parameters and a scalar ``t`` that is shape ``(3,)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layout import channels_first

SIGNALS = ("d_x", "d_y", "d_theta")


def _time_axes(t, params):
    """``t`` reshaped so that its axes come before the parameters' run and channel axes."""
    t = np.asarray(t, dtype=float)
    return t.reshape(t.shape + (1,) * np.ndim(params))


@dataclass(frozen=True)
class NoDisturbance:
    """No disturbance: d(t) = 0."""

    def __call__(self, t) -> np.ndarray:
        return np.zeros(np.shape(t) + (3,))


@dataclass(frozen=True)
class Sinusoid:
    """A sinusoid per channel: d_i(t) = a_i·sin(2π f_i t + φ_i).

    Parameters
    ----------
    amplitude, frequency, phase : array_like, shape (..., 3)
        ``a`` [m/s, m/s, rad/s], ``f`` [Hz], ``φ`` [rad].
    """

    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray

    def __post_init__(self):
        # a·sin(ωt + φ) = (a·cos φ)·sin ωt + (a·sin φ)·cos ωt: when only a and φ vary per run (a
        # batch), the sines are taken per time and channel, not per run. The constants are kept
        # channels first, so that the batch's (time, channel, run) products run over contiguous
        # runs; the result is returned channels last (wmrctl.core.layout).
        a = np.asarray(self.amplitude, dtype=float)
        phase = np.asarray(self.phase, dtype=float)
        omega = 2.0 * np.pi * np.asarray(self.frequency, dtype=float)
        ndim = max(a.ndim, phase.ndim, omega.ndim)

        def first(x):
            return np.ascontiguousarray(channels_first(x.reshape((1,) * (ndim - x.ndim) + x.shape)))

        object.__setattr__(self, "_a_cos", first(a * np.cos(phase)))
        object.__setattr__(self, "_a_sin", first(a * np.sin(phase)))
        object.__setattr__(self, "_omega", first(omega))

    def coefficients(self):
        """``(a·cos φ, a·sin φ, ω)``, channels last (shape ``(..., 3)``): the source is
        ``d(t) = (a·cos φ)·sin ωt + (a·sin φ)·cos ωt``, ω = 2π f [rad/s]."""
        return tuple(np.moveaxis(c, 0, -1) for c in (self._a_cos, self._a_sin, self._omega))

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        wt = self._omega * t.reshape(t.shape + (1,) * self._omega.ndim)
        d = self._a_cos * np.sin(wt)
        d += self._a_sin * np.cos(wt)
        # Channels last again (a transposed view; np.moveaxis costs more per call).
        order = tuple(range(t.ndim)) + tuple(range(t.ndim + 1, d.ndim)) + (t.ndim,)
        return d.transpose(order)


@dataclass(frozen=True)
class Step:
    """A step per channel: d_i(t) = a_i for t >= start_time [s], else 0."""

    amplitude: np.ndarray
    start_time: float

    def __call__(self, t) -> np.ndarray:
        t = _time_axes(t, self.amplitude)
        return np.where(t >= self.start_time, self.amplitude, 0.0)


@dataclass(frozen=True)
class Noise:
    """Seeded band-limited noise: per channel a sum of K sinusoids below ``bandwidth``.

    Frequencies are uniform in (0, bandwidth] Hz and phases uniform in [0, 2π), drawn once from
    ``seed``; each component has amplitude ``rms·sqrt(2/K)``, so the channel's RMS over a long
    window is ``rms``. The same seed gives the same signal, call after call.
    """

    amplitude: np.ndarray
    bandwidth: float
    seed: int
    components: int = 32

    def __post_init__(self):
        rng = np.random.default_rng(self.seed)
        k = int(self.components)
        object.__setattr__(self, "_freq", rng.uniform(0.0, 1.0, (3, k)) * self.bandwidth)
        object.__setattr__(self, "_phase", rng.uniform(0.0, 2.0 * np.pi, (3, k)))
        object.__setattr__(self, "_scale", np.sqrt(2.0 / k))

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        phase = 2.0 * np.pi * self._freq * t[..., None, None] + self._phase
        unit = np.sin(phase).sum(axis=-1) * self._scale
        amplitude = np.asarray(self.amplitude, dtype=float)
        unit = unit.reshape(t.shape + (1,) * (amplitude.ndim - 1) + (3,))
        return amplitude * unit


def make_disturbance(config):
    """Build the disturbance source of a scenario's ``[disturbance]`` section."""
    kind = config.kind
    if kind == "none":
        return NoDisturbance()
    if kind == "sinusoid":
        return Sinusoid(
            np.asarray(config.amplitude, float),
            np.asarray(config.frequency, float),
            np.asarray(config.phase, float),
        )
    if kind == "step":
        return Step(np.asarray(config.amplitude, float), float(config.start_time))
    if kind == "noise":
        return Noise(
            np.asarray(config.amplitude, float),
            float(config.bandwidth),
            int(config.seed),
            int(config.components),
        )
    raise ValueError(f"unknown disturbance kind {kind!r}")
