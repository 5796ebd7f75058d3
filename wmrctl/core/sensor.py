"""Pose measurement noise: the seeded, time-deterministic error of the pose the controller reads.

With a ``[sensor] kind = "noise"`` section the plant moves on its true pose q_k and the control
step is given the measured pose ``q_meas,k = q_k + n_k``, where ``n_k = (n_x, n_y, n_theta)`` is
white Gaussian noise with zero mean and standard deviation ``position_rms`` [m] on x and on y and
``heading_rms`` [rad] on theta, independent between channels, samples and seeds.

Why a counter-based generator
-----------------------------
Every engine must see the same n_k: the direct loop steps all runs of a batch chunk by chunk,
python-control evaluates a block's output several times per sample, the MuJoCo loop has no run
axis. A stream drawn from a stateful generator would depend on how many values were drawn
before, so on call order, chunking and the number of runs. Here ``n_k`` is a pure function of
``(seed, k, channel)``, with ``k = round(t / dt)`` the sample index:

1. ``s = mix(seed + G)``: the SplitMix64 state of the seed (``G = 0x9E3779B97F4A7C15``, the
   64-bit golden ratio, and ``mix`` the SplitMix64 finaliser, an invertible avalanche hash of a
   64-bit word);
2. ``b_i = mix(s + (i + 1) G)`` with ``i = 6 k + 2 c + j`` (channel c = 0, 1, 2 for x, y, theta,
   j = 0, 1): the i-th output of the SplitMix64 generator started at s, read at a position
   instead of stepped to it (SplitMix64 is a counter generator: its i-th output is exactly this);
3. two uniforms from the top 53 bits, ``u_1 = (b_0 >> 11 + 1) 2^-53`` in (0, 1] and
   ``u_2 = (b_1 >> 11) 2^-53`` in [0, 1);
4. Box-Muller, ``z = sqrt(-2 ln u_1) cos(2 pi u_2)``, a standard normal; ``n = rms z``.

SplitMix64 passes BigCrush as a sequential generator, and steps 1-2 are that generator; seeds
give unrelated streams (their states are hashed apart; two streams overlap only if their states
differ by a multiple of G smaller than 6 N, a chance of ~6 N 2^-64 for N samples). The tests
check the moments, the independence of the channels and of consecutive samples, and that the
value at a sample does not depend on how it was asked for. It is not a cryptographic generator.

Everything broadcasts over a leading run axis: ``seed`` of shape (R,) and ``rms`` of shape
(R, 3) give per-run noise, and ``PoseNoise.at(k)`` returns ``k.shape + (R, 3)`` (time axes first,
then runs, then channels, as :mod:`wmrctl.core.disturbance`). NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "SENSOR_SIGNALS",
    "PoseNoise",
    "make_sensor",
    "standard_normal",
]

#: Internal signals of the python-control loop with a sensor (:mod:`wmrctl.systems.diagram`):
#: the plant's true pose and the true posture error, logged as ``x, y, theta, e_x, e_y, e_theta``
#: while the blocks of Fig. 3 read the measured ones under those names. Reserved: a controller
#: may not log a signal of these names.
SENSOR_SIGNALS = ("x_true", "y_true", "theta_true", "e_x_true", "e_y_true", "e_theta_true")

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX_1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX_2 = np.uint64(0x94D049BB133111EB)
_TWO_M53 = 2.0**-53

#: Counter positions per sample: 3 channels x 2 uniforms.
_PER_SAMPLE = 6


def _mix(z):
    """SplitMix64 finaliser of uint64 words (wraps modulo 2^64, as it is defined)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX_1
    z = (z ^ (z >> np.uint64(27))) * _MIX_2
    return z ^ (z >> np.uint64(31))


def _as_u64(values, what):
    arr = np.asarray(values)
    if arr.dtype.kind == "f":
        if not (np.all(np.isfinite(arr)) and np.all(arr == np.floor(arr))):
            raise ValueError(f"{what} must be whole numbers, got {values!r}")
    if np.any(arr < 0):
        raise ValueError(f"{what} must be >= 0, got {values!r}")
    return arr.astype(np.uint64)


def standard_normal(seed, k, channel):
    """Standard normal z(seed, k, channel) of the counter-based generator (module docstring).

    Parameters
    ----------
    seed, k, channel : array_like of int, all >= 0
        Seed, sample index and channel (0, 1, 2 for x, y, theta); broadcast together.

    Returns
    -------
    numpy.ndarray of float
        The broadcast shape; each value depends only on its own (seed, k, channel).
    """
    s = _as_u64(seed, "seed")
    k = _as_u64(k, "sample index k")
    c = _as_u64(channel, "channel")
    # uint64 arithmetic wraps modulo 2^64 by definition of the hash; NumPy warns on 0-d overflow.
    with np.errstate(over="ignore"):
        state = _mix(np.atleast_1d(s) + _GOLDEN)
        first = k * np.uint64(_PER_SAMPLE) + np.uint64(2) * c
        b0 = _mix(state + (first + np.uint64(1)) * _GOLDEN)
        b1 = _mix(state + (first + np.uint64(2)) * _GOLDEN)
    u1 = ((b0 >> np.uint64(11)).astype(float) + 1.0) * _TWO_M53
    u2 = (b1 >> np.uint64(11)).astype(float) * _TWO_M53
    z = np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
    return z.reshape(np.broadcast_shapes(np.shape(seed), np.shape(k), np.shape(channel)))


@dataclass(frozen=True)
class PoseNoise:
    """White Gaussian pose noise ``n_k = rms * z(seed, k, channel)``, a function of k only.

    Parameters
    ----------
    rms : array_like, shape (..., 3)
        Standard deviation per channel ``[x [m], y [m], theta [rad]]``; leading run axes allowed.
    seed : array_like of int, shape (...)
        Seed per run (or one for all).
    dt : float
        Sample time [s]: ``n(t) = n_k`` with ``k = round(t / dt)``.
    """

    rms: np.ndarray
    seed: np.ndarray
    dt: float

    def __post_init__(self):
        rms = np.asarray(self.rms, dtype=float)
        seed = _as_u64(self.seed, "seed")
        object.__setattr__(self, "rms", rms)
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "run_shape", np.broadcast_shapes(rms.shape[:-1], seed.shape))

    def at(self, k) -> np.ndarray:
        """Noise at sample index ``k`` (int or array): shape ``k.shape + run_shape + (3,)``."""
        k = np.asarray(k)
        lead = k.shape
        runs = self.run_shape
        kk = k.reshape(lead + (1,) * len(runs) + (1,))
        seed = self.seed.reshape(self.seed.shape + (1,))
        z = standard_normal(seed, kk, np.arange(3))
        return z * self.rms

    def __call__(self, t) -> np.ndarray:
        """Noise at time(s) ``t`` [s] of the sample grid: :meth:`at` of ``round(t / dt)``."""
        return self.at(np.rint(np.asarray(t, dtype=float) / self.dt).astype(np.int64))


def make_sensor(config, dt):
    """The noise of a scenario's ``[sensor]`` section at sample time ``dt`` [s]; None for none.

    ``config`` has ``kind`` and, for ``"noise"``, ``position_rms`` [m], ``heading_rms`` [rad]
    and ``seed``, each a scalar or an array with the run first (the batch engine's per-run
    values).
    """
    kind = config.kind
    if kind == "none":
        return None
    if kind == "noise":
        pos = np.asarray(config.position_rms, dtype=float)
        head = np.asarray(config.heading_rms, dtype=float)
        pos, head = np.broadcast_arrays(pos, head)
        return PoseNoise(np.stack([pos, pos, head], axis=-1), np.asarray(config.seed), float(dt))
    raise ValueError(f"unknown sensor kind {kind!r}")
