"""Fuzzy logic controllers (FLC 1 and FLC 2) of the paper, eqs. (12)-(13) and Tables I-II.

Each FLC maps two normalised inputs ``x1, x2`` in ``[-1, 1]`` to one normalised output in
``[-1, 1]``: FLC 1 maps ``(e_x, ∫e_x dt)`` to ``ṽ_fb`` (Table I) and FLC 2 maps ``(e_y, e_θ)`` to
``w̃_fb`` (Table II). The scaling of the physical errors into ``[-1, 1]``, the output gains
``k_v, k_w`` of eqs. (10)-(11) and the loop sign are the controller module's job, not this one's.

Inference (eq. 12)
------------------
Product inference over the 49 rules ``R_ij: if x1 is A_i and x2 is B_j then u is C_ij`` with
center-average defuzzification over output singletons ``ū_ij`` (the peaks of the output sets)::

    f(x1, x2) = Σ_ij ū_ij μ_i(x1) μ_j(x2) / Σ_ij μ_i(x1) μ_j(x2).

Because every pair of input terms has a rule, the sums factorise::

    num = μ(x1)ᵀ U μ(x2),        den = (Σ_i μ_i(x1)) (Σ_j μ_j(x2)),

with ``U`` the 7×7 matrix of output singletons. This is what makes one evaluation cost a few
microseconds instead of the tens of milliseconds of :mod:`skfuzzy.control`.

Memberships (eq. 13, with its missing ``exp`` restored)
-------------------------------------------------------
``μ(x) = a · exp(-½ ((x - x̄)/σ)²)``, ``0 < a ≤ 1``, i.e. ``a * skfuzzy.membership.gaussmf(x, x̄,
σ)``. The paper gives neither the universes nor σ nor a; the choices here are:

* universe ``[-1, 1]`` for every input and for the output, seven terms ``NL N NS Z PS P PL`` with
  centres ``np.linspace(-1, 1, 7)`` (spacing 1/3); output singletons ``ū`` at the same centres;
* ``σ = 0.15`` by default: neighbouring sets (1/3 apart) cross at ``exp(-½ (1/6/0.15)²) ≈ 0.54``,
  i.e. near 0.5, so that every point of the universe is covered by about two terms and the surface
  is smooth without being flat (larger σ blurs the table toward a plane, smaller σ makes it a
  staircase). σ may also be a 7-vector (one width per term);
* height ``a = 1`` for every term by default; a 7-vector of heights is accepted. A common height
  cancels in eq. (12); unequal heights re-weight the terms. Odd symmetry ``f(-a, -b) = -f(a, b)``
  holds when σ and a are symmetric about Z (the defaults are).

Clipping
--------
Inputs are clipped to ``[-1, 1]`` before fuzzification, because the universe ends there: the
outermost terms NL/PL are meant to cover everything beyond it, so beyond ±1 the output saturates at
the value of the outermost rules. Without the clip, the Gaussians of NL/PL would decay again far
outside the universe and the ratio in eq. (12) would be dominated by whichever Gaussian decays
slowest (a meaningless, and for large inputs 0/0, result). ±inf is therefore accepted (it clips);
NaN has no meaningful clip and raises ``ValueError``.

The sign of the tables is kept exactly as printed (Table I maps (PL, PL) to NL); making the loop
stabilising is done by the controller module.

The :mod:`skfuzzy.control` twin
-------------------------------
:func:`to_skfuzzy` builds the same FLC as a :class:`skfuzzy.control.ControlSystem` (for
cross-checks and for skfuzzy's plots) and :func:`skfuzzy_evaluate` evaluates it. It reproduces
eq. (12) to ~3e-6 (default resolution) with product AND, additive accumulation, narrow
symmetric output triangles and small rule weights (see :func:`to_skfuzzy` for why each is needed).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from skfuzzy.membership import gaussmf, trimf

__all__ = [
    "CENTRES",
    "FLC",
    "TABLE_I",
    "TABLE_II",
    "TERMS",
    "skfuzzy_evaluate",
    "to_skfuzzy",
]

#: The seven linguistic terms, negative large to positive large (the text calls N, P NM, PM).
TERMS = ("NL", "N", "NS", "Z", "PS", "P", "PL")

#: Term centres on the normalised universe [-1, 1] (inputs and output singletons alike).
CENTRES = np.linspace(-1.0, 1.0, len(TERMS))
CENTRES.flags.writeable = False

#: Smallest Gaussian width σ [normalised units]. The centres are 1/3 apart, so an input is at
#: most 1/6 from the nearest one; its membership exp(-(1/6)² / (2σ²)) underflows to 0 for
#: σ < 0.0045, and with every membership 0 eq. (12) is 0/0. At σ = 0.01 the rule base is already
#: a lookup of the nearest centre (the next membership is e^-139 of it); narrower is no other
#: controller, only a division by zero.
MIN_SIGMA = 0.01

_INDEX = {name: k for k, name in enumerate(TERMS)}

# Input types that FLC.evaluate treats as scalars without a numpy conversion.
_SCALAR_TYPES = (float, int, np.float64)


def _table(text):
    """Parse a 7-line whitespace-separated rule table into a tuple of term-name tuples."""
    return tuple(tuple(line.split()) for line in text.strip().splitlines())


#: Table I (FLC 1, output ṽ_fb): rows e_x from NL to PL, columns ∫e_x from NL to PL.
TABLE_I = _table(
    """
    PL PL PL P  P  PS Z
    PL PL P  P  PS Z  NS
    PL P  P  PS Z  NS N
    P  P  PS Z  NS N  N
    P  PS Z  NS N  N  NL
    PS Z  NS N  N  NL NL
    Z  NS N  N  NL NL NL
    """
)

#: Table II (FLC 2, output w̃_fb): rows e_y from NL to PL, columns e_θ from NL to PL.
#: (The paper's caption misprints "FLC 1"; its entries are the same as Table I's.)
TABLE_II = _table(
    """
    PL PL PL P  P  PS Z
    PL PL P  P  PS Z  NS
    PL P  P  PS Z  NS N
    P  P  PS Z  NS N  N
    P  PS Z  NS N  N  NL
    PS Z  NS N  N  NL NL
    Z  NS N  N  NL NL NL
    """
)

# Message of the numpy DeprecationWarning that skfuzzy.control 0.5.0's compute() triggers by
# calling np.maximum(a, b, out) with `out` positional (numpy >= 2.4 wording).
_SKFUZZY_WARNING = r"Passing more than 2 positional arguments to np\.maximum"


def _per_term(value, name, lo, hi, hi_open, closed_low=False):
    """Validate a scalar or 7-vector parameter; return it as float or tuple of floats."""
    arr = np.asarray(value, dtype=float)
    if arr.shape not in ((), (len(TERMS),)):
        raise ValueError(f"{name} must be a scalar or a {len(TERMS)}-vector, got shape {arr.shape}")
    above = (arr >= lo) if closed_low else (arr > lo)
    bad = ~(above & ((arr < hi) if hi_open else (arr <= hi)))
    if np.any(bad):
        bound = f"{lo} {'<=' if closed_low else '<'} {name} {'<' if hi_open else '<='} {hi}"
        raise ValueError(f"{name} must satisfy {bound}, got {value!r}")
    return float(arr) if arr.ndim == 0 else tuple(float(v) for v in arr)


def _check_nan(x, name):
    """Raise ValueError if the array ``x`` contains NaN."""
    if np.isnan(x).any():
        raise ValueError(
            f"FLC input {name} is NaN: eq. (12) has no defined output for NaN "
            "(check the error signal and its normalising gain upstream)"
        )


@dataclass(frozen=True)
class FLC:
    """Two-input fuzzy logic controller of eq. (12) on the normalised universe [-1, 1].

    Parameters
    ----------
    table : tuple of tuple of str
        7×7 rule table of term names (:data:`TERMS`): entry ``[i][j]`` is the output term of the
        rule "if x1 is ``TERMS[i]`` and x2 is ``TERMS[j]``", e.g. :data:`TABLE_I`.
    sigma : float or sequence of 7 floats, optional
        Width σ of the Gaussian input memberships (normalised units), per term if a 7-vector.
        Default 0.15: neighbouring sets cross near 0.5.
    height : float or sequence of 7 floats, optional
        Height ``a`` of the memberships, ``0 < a <= 1`` (eq. 13), per term if a 7-vector.

    Notes
    -----
    The same σ and heights are used for both inputs. The output matrix ``U`` of singletons and the
    Gaussian constants are precomputed at construction. Two scalar inputs are evaluated in plain
    Python (``math.exp``, an unrolled 7×7 product: ~6 µs), arrays with one ``np.exp`` per input
    and the factorised form (~0.2 µs per point in a batch of 10,000).

    Examples
    --------
    >>> flc1 = FLC(TABLE_I)
    >>> round(flc1.evaluate(0.5, 0.0), 4)
    -0.4869
    >>> flc1.evaluate([0.5, 2.0], 0.0).round(4)  # 2.0 is clipped to 1.0
    array([-0.4869, -0.687 ])
    """

    table: tuple
    sigma: float | tuple = 0.15
    height: float | tuple = 1.0
    # Precomputed, read-only: output singletons U[i, j] = ū of table[i][j]; the Gaussian exponent
    # factor q = -1/(2σ²) and log(a), so that μ = exp(q (x - x̄)² + log a) is one np.exp.
    U: np.ndarray = field(init=False, repr=False, compare=False)
    _q: np.ndarray = field(init=False, repr=False, compare=False)
    _loga: np.ndarray = field(init=False, repr=False, compare=False)
    # Uᵀ with a row of ones below it: one matrix product gives Σ_i U_ij μ_i and Σ_i μ_i.
    _UT1: np.ndarray = field(init=False, repr=False, compare=False)
    _has_height: bool = field(init=False, repr=False, compare=False)
    # The same constants as Python lists for the scalar fast path (math.exp is cheaper than numpy
    # for seven numbers).
    _lists: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        table = tuple(tuple(str(t) for t in row) for row in self.table)
        if len(table) != len(TERMS) or any(len(row) != len(TERMS) for row in table):
            raise ValueError(f"table must be {len(TERMS)}×{len(TERMS)} (one rule per term pair)")
        unknown = {t for row in table for t in row} - set(TERMS)
        if unknown:
            raise ValueError(f"unknown term(s) {sorted(unknown)} in table; terms are {TERMS}")
        sigma = _per_term(self.sigma, "sigma", MIN_SIGMA, math.inf, True, closed_low=True)
        height = _per_term(self.height, "height", 0.0, 1.0, False)

        u = np.array([[CENTRES[_INDEX[t]] for t in row] for row in table])
        q = np.broadcast_to(-0.5 / np.square(sigma), CENTRES.shape).copy()
        loga = np.broadcast_to(np.log(height), CENTRES.shape).copy()
        for arr in (u, q, loga):
            arr.flags.writeable = False
        lists = (CENTRES.tolist(), q.tolist(), loga.tolist(), u.tolist())
        # frozen dataclass: the validated/precomputed values are set once, here.
        for name, value in (
            ("table", table),
            ("sigma", sigma),
            ("height", height),
            ("U", u),
            ("_q", q),
            ("_loga", loga),
            ("_UT1", np.vstack([u.T, np.ones((1, len(TERMS)))])),
            ("_has_height", bool(np.any(loga != 0.0))),
            ("_lists", lists),
        ):
            object.__setattr__(self, name, value)

    def constants(self):
        """The precomputed constants of eq. (12), for a compiled evaluation of the same FLC.

        Returns
        -------
        centres, U, q, loga : numpy.ndarray
            Term centres x̄ (7,), output singletons U (7, 7), Gaussian exponent factors
            q = −1/(2σ²) (7,) and log heights log a (7,): μ_k(x) = exp(q_k (x − x̄_k)² + log a_k).
        """
        return CENTRES, self.U, self._q, self._loga

    def membership(self, x):
        """Membership degrees of ``x`` in the seven input terms (eq. 13), without clipping.

        Parameters
        ----------
        x : array_like
            Normalised input(s).

        Returns
        -------
        ndarray
            Shape ``np.shape(x) + (7,)``: ``a_k * gaussmf(x, x̄_k, σ_k)`` for each term ``k``.
        """
        x = np.asarray(x, dtype=float)[..., None]
        sigma = np.broadcast_to(self.sigma, CENTRES.shape)
        return np.asarray(self.height) * gaussmf(x, CENTRES, sigma)

    def _mu(self, x):
        """Memberships of already clipped inputs (same as :meth:`membership`, one np.exp)."""
        d = x[..., None] - CENTRES
        return np.exp(self._q * (d * d) + self._loga)

    def _evaluate_scalar(self, x1, x2):
        """Eq. (12) for two Python floats, in plain Python.

        For seven numbers per input, ``math.exp`` and an unrolled 7×7 product are faster than
        any sequence of numpy calls (each numpy call costs ~1 µs of overhead here, whatever the
        size); this path is what the closed loop hits at every sample.
        """
        if x1 != x1 or x2 != x2:  # NaN is the only float not equal to itself
            _check_nan(np.array([x1, x2]), "x1/x2")
        x1 = -1.0 if x1 < -1.0 else (1.0 if x1 > 1.0 else x1)
        x2 = -1.0 if x2 < -1.0 else (1.0 if x2 > 1.0 else x2)
        c, q, loga, u = self._lists
        exp = math.exp
        m1 = [exp(qk * (x1 - ck) * (x1 - ck) + lk) for ck, qk, lk in zip(c, q, loga, strict=True)]
        m2 = [exp(qk * (x2 - ck) * (x2 - ck) + lk) for ck, qk, lk in zip(c, q, loga, strict=True)]
        a0, a1, a2, a3, a4, a5, a6 = m2
        num = 0.0
        for m1i, (r0, r1, r2, r3, r4, r5, r6) in zip(m1, u, strict=True):
            num += m1i * (r0 * a0 + r1 * a1 + r2 * a2 + r3 * a3 + r4 * a4 + r5 * a5 + r6 * a6)
        return num / (sum(m1) * sum(m2))

    def _mu_first(self, x):
        """Memberships of clipped inputs with the terms on the *first* axis: ``(7,) + x.shape``.

        A batch of R inputs then gives seven contiguous rows of R numbers, which NumPy's ufuncs
        and the 7×7 contraction run through far faster than R rows of seven (wmrctl.core.layout).
        """
        col = (len(TERMS),) + (1,) * x.ndim
        # In place on one fresh array: a batch step makes no other temporaries of this size.
        m = x - CENTRES.reshape(col)
        np.multiply(m, m, out=m)
        np.multiply(m, self._q.reshape(col), out=m)
        if self._has_height:
            np.add(m, self._loga.reshape(col), out=m)
        return np.exp(m, out=m)

    def _evaluate_array(self, x1, x2):
        """Eq. (12), factorised, for float arrays of any broadcastable shapes."""
        _check_nan(x1, "x1")
        _check_nan(x2, "x2")
        ndim = max(x1.ndim, x2.ndim)
        # Same number of axes for both, so that the term axis leads in both (clip: see docs).
        x1 = np.minimum(np.maximum(x1, -1.0), 1.0).reshape((1,) * (ndim - x1.ndim) + x1.shape)
        x2 = np.minimum(np.maximum(x2, -1.0), 1.0).reshape((1,) * (ndim - x2.ndim) + x2.shape)
        m1 = self._mu_first(x1)
        m2 = self._mu_first(x2)
        # num = Σ_j (Σ_i U_ij μ_i(x1)) μ_j(x2); den = Σ_i μ_i(x1) · Σ_j μ_j(x2).
        n = len(TERMS)
        rows = (self._UT1 @ m1.reshape(n, -1)).reshape((n + 1,) + m1.shape[1:])
        if m1.shape == m2.shape:
            num = np.einsum("j...,j...->...", rows[:n], m2)
        else:
            num = np.sum(rows[:n] * m2, axis=0)
        return num / (rows[n] * m2.sum(axis=0))

    def evaluate(self, x1, x2):
        """Crisp output of eq. (12) for normalised inputs.

        Parameters
        ----------
        x1, x2 : float or array_like
            Normalised inputs (FLC 1: ``e_x`` and ``∫e_x``; FLC 2: ``e_y`` and ``e_θ``), broadcast
            against each other (leading run/time axes are fine). Values beyond ±1 (including
            ±inf) are clipped to ±1: the universe ends there and the outermost rules saturate.

        Returns
        -------
        float or ndarray
            A float if both inputs are scalars (or 0-d arrays), else an array of the broadcast
            shape. Always within [-1, 1] (a convex combination of the singletons).

        Raises
        ------
        ValueError
            If any input is NaN.
        """
        # Two scalars (the closed loop, one sample) take the plain-Python path; np.float64 is a
        # float subclass but listed so that the exact-type test stays a cheap tuple lookup.
        if type(x1) not in _SCALAR_TYPES or type(x2) not in _SCALAR_TYPES:
            a1 = np.asarray(x1, dtype=float)
            a2 = np.asarray(x2, dtype=float)
            if a1.ndim or a2.ndim:
                return self._evaluate_array(a1, a2)
        return self._evaluate_scalar(float(x1), float(x2))

    def firing(self, x1, x2):
        """Normalised rule firing strengths (the fuzzy basis functions ξ of eq. 12).

        Parameters
        ----------
        x1, x2 : float
            Normalised inputs (clipped to [-1, 1]; NaN raises ``ValueError``).

        Returns
        -------
        ndarray, shape (7, 7)
            ``w[i, j] = μ_i(x1) μ_j(x2) / Σ μ μ``: the share of rule (``TERMS[i]``, ``TERMS[j]``)
            in the output, laid out like the table (rows x1, columns x2). Sums to 1, and
            ``np.sum(w * flc.U)`` equals :meth:`evaluate`.
        """
        if np.ndim(x1) or np.ndim(x2):
            raise ValueError("firing() takes scalar inputs; use evaluate() for arrays")
        x = np.array([x1, x2], dtype=float)
        _check_nan(x, "x1/x2")
        m = self._mu(np.clip(x, -1.0, 1.0))
        w = np.outer(m[0], m[1])
        return w / w.sum()

    def slopes(self, h=1e-5):
        """Partial derivatives ``(∂f/∂x1, ∂f/∂x2)`` of eq. (12) at the origin (normalised units).

        Central differences with step ``h``: the surfaces are smooth on the scale of σ (0.15),
        so 1e-5 leaves a truncation error ~1e-10.
        """
        d1 = (self.evaluate(h, 0.0) - self.evaluate(-h, 0.0)) / (2 * h)
        d2 = (self.evaluate(0.0, h) - self.evaluate(0.0, -h)) / (2 * h)
        return float(d1), float(d2)

    def surface(self, n=101):
        """Control surface on an ``n``×``n`` grid of [-1, 1]² (gensurf-style plots).

        Parameters
        ----------
        n : int, optional
            Number of grid points per input.

        Returns
        -------
        x1, x2, f : ndarray, each shape (n, n)
            ``np.meshgrid(..., indexing="ij")`` grids (rows x1, columns x2, as in the table) and
            ``f = evaluate(x1, x2)``; ready for ``ax.plot_surface(x1, x2, f)``.
        """
        g = np.linspace(-1.0, 1.0, int(n))
        x1, x2 = np.meshgrid(g, g, indexing="ij")
        return x1, x2, self.evaluate(x1, x2)


def to_skfuzzy(flc, inputs=("e_x", "int_e_x"), output="v_fb", resolution=1201, weight=1e-6):
    """Build the :mod:`skfuzzy.control` twin of ``flc`` (same table, same memberships).

    Parameters
    ----------
    flc : FLC
        The controller to reproduce.
    inputs : tuple of 2 str, optional
        Labels of the Antecedents for ``x1`` and ``x2`` (e.g. ``("e_y", "e_theta")`` for FLC 2).
    output : str, optional
        Label of the Consequent (e.g. ``"w_fb"`` for FLC 2).
    resolution : int, optional
        Number of grid points on [-1, 1]; ``resolution - 1`` must be a multiple of 6 so that the
        seven centres are grid points. skfuzzy interpolates the memberships linearly between grid
        points, so the agreement with :meth:`FLC.evaluate` is ``O(step² / σ²)``: ~3e-6 at 1201.
    weight : float, optional
        Weight of every rule (a common factor, which cancels in eq. 12; see Notes).

    Returns
    -------
    skfuzzy.control.ControlSystem
        The 49-rule system; evaluate it with :func:`skfuzzy_evaluate`. Its input/output labels are
        stored on it as the attribute ``wmrctl_io = (inputs, output)``.

    Notes
    -----
    skfuzzy's Mamdani machinery reproduces eq. (12) only with these choices:

    * Antecedents on the grid of [-1, 1] with terms ``a * gaussmf`` (the same as
      :meth:`FLC.membership`);
    * product AND: every Rule gets ``and_func=np.multiply`` (the default is ``np.fmin``);
    * additive accumulation: the Consequent's ``accumulation_method`` is ``np.add`` (the default
      is ``np.fmax``), so a term used by several rules sums their firing strengths;
    * output sets: triangles one grid step wide on each side of ``ū``, on a grid extended by one
      step beyond ±1 (so the PL/NL triangles are not cut in half). They do not overlap, so
      skfuzzy's max over terms is a sum, and each clipped triangle is symmetric, so its centroid
      is exactly ``ū``;
    * small rule weights: a triangle of half-width ``g`` clipped at level ``s`` has area
      ``g s (2 - s)``, not proportional to ``s``; with weight 1 the centroid is off by ~3e-2.
      Scaling every activation by ``weight = 1e-6`` makes the area linear in ``s`` to ~1e-6 and
      cancels in the centroid.
    """
    if len(inputs) != 2 or len({*inputs, output}) != 3:
        raise ValueError("need two distinct input labels and a different output label")
    resolution = int(resolution)
    if resolution < 13 or (resolution - 1) % 6:
        raise ValueError(f"resolution - 1 must be a positive multiple of 6, got {resolution}")
    if not 0.0 < weight <= 1.0:
        raise ValueError(f"weight must be in (0, 1], got {weight}")
    grid = np.linspace(-1.0, 1.0, resolution)
    step = grid[1] - grid[0]
    ugrid = np.linspace(-1.0 - step, 1.0 + step, resolution + 2)
    mu = flc.membership(grid)  # (resolution, 7)
    # skfuzzy.control imports matplotlib.pyplot: only the twin needs it, not the NumPy FLC.
    from skfuzzy import control as skctrl

    ante = [skctrl.Antecedent(grid, label) for label in inputs]
    cons = skctrl.Consequent(ugrid, output, defuzzify_method="centroid")
    cons.accumulation_method = np.add
    for k, name in enumerate(TERMS):
        for var in ante:
            var[name] = mu[:, k]
        cons[name] = trimf(ugrid, [CENTRES[k] - step, CENTRES[k], CENTRES[k] + step])
    rules = [
        skctrl.Rule(
            ante[0][TERMS[i]] & ante[1][TERMS[j]],
            cons[flc.table[i][j]] % weight,
            label=f"{TERMS[i]}&{TERMS[j]}->{flc.table[i][j]}",
            and_func=np.multiply,
        )
        for i in range(len(TERMS))
        for j in range(len(TERMS))
    ]
    system = skctrl.ControlSystem(rules)
    system.wmrctl_io = (tuple(inputs), output)
    return system


def skfuzzy_evaluate(system, x1, x2):
    """Evaluate a :func:`to_skfuzzy` system at one point with a fresh simulation.

    Parameters
    ----------
    system : skfuzzy.control.ControlSystem
        A system built by :func:`to_skfuzzy`.
    x1, x2 : float
        Normalised inputs; clipped to [-1, 1] like :meth:`FLC.evaluate`.

    Returns
    -------
    float
        The crisp (centroid) output.

    Raises
    ------
    ValueError
        If an input is NaN (skfuzzy would pass it silently and return a wrong output), not a
        scalar, or ``system`` was not built by :func:`to_skfuzzy`.

    Notes
    -----
    Simulations on one ControlSystem share their state through the Term objects, keyed by the
    inputs; with additive accumulation a stale state from an earlier run at the same inputs would
    be added to the new one. Hence a fresh ``ControlSystemSimulation(cache=False)`` per call,
    ``reset()`` before the run (clears what other simulations left) and no caching after it. Not
    thread-safe; costs ~0.1 s per call (skfuzzy rebuilds the rule order on every pass).
    """
    io = getattr(system, "wmrctl_io", None)
    if io is None:
        raise ValueError("system was not built by wmrctl.core.fuzzy.to_skfuzzy")
    (label1, label2), output = io
    if np.ndim(x1) or np.ndim(x2):
        raise ValueError("skfuzzy_evaluate() takes scalar inputs")
    x = np.array([x1, x2], dtype=float)
    _check_nan(x, "x1/x2")
    x = np.clip(x, -1.0, 1.0)
    # skfuzzy.control imports matplotlib.pyplot: only the twin needs it, not the NumPy FLC.
    from skfuzzy import control as skctrl

    sim = skctrl.ControlSystemSimulation(system, cache=False)
    sim.reset()
    sim.input[label1] = float(x[0])
    sim.input[label2] = float(x[1])
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", message=_SKFUZZY_WARNING, category=DeprecationWarning, module=r"skfuzzy\."
        )
        sim.compute()
    return float(sim.output[output])
