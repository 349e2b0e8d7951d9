"""4th-order discrete chain model of a UAV per horizontal axis (seed 001, ARCHITECTURE.md §6.2).

Seed 001 ("Analysis of 4th Order UAV Multi-agent Systems", Section II,
eqs. (1)-(3)) linearises a quadrotor about hover and writes each horizontal
axis as a chain of four integrators with state

    X = [r, r', r'', r''']  (position, velocity, attitude angle, angular rate)

and the discrete model ``X(k+1) = A_bar X(k) + B_bar u(k)`` (eq. (1); the
per-axis blocks of eq. (2) are ``A_bar``, ``B_bar``), with

    A_bar = [[1, dt, dt^2/2, dt^3/6],
             [0, 1,  dt,     dt^2/2],
             [0, 0,  1,      dt    ],
             [0, 0,  0,      1     ]]
    B_bar = [dt^4/24, dt^3/6, dt^2/2, dt]^T                        (eq. (3))

Reconstruction note.  The seed prints ``dt/2`` as the last entry of
``B_bar``.  That is not the discretisation of ``r'''' = u``: the exact
zero-order-hold (ZOH) value is ``int_0^dt ds = dt`` (the other three entries
are the ZOH values ``dt^4/24, dt^3/6, dt^2/2``, so the printed one is an
inconsistency of the extraction or of the report).  ARCHITECTURE.md §6.2
fixes ``dt`` as the default (``b_convention="zoh"``); the literal printed
value is available as ``b_convention="report"`` for comparison only.  The
ZOH reading is also the one that makes the seed's stated sampling outcomes
true (Fig. 5 lattice erratic at Td = 0.2 s, no convergence at dt = 0.3 s,
see ``uav_level2_formation.laws.consensus``); with ``dt/2`` both loops would
be stable.

With the ZOH ``B_bar`` the step is *exact*: for ``u`` held over the step,
``X(k+1)`` equals the continuous solution of ``r'''' = u`` at ``t + dt``
(``A_bar = expm(A_c dt)``, ``B_bar = int_0^dt expm(A_c s) ds b_c``).

Physical meaning of the states (linearised about hover, small angles): the
third state is the horizontal acceleration, ``r'' = g tan(theta) ~ g theta``
with ``theta`` the tilt that accelerates along this axis (pitch for x, roll
for y); the fourth is ``r''' ~ g theta'``; the input ``u = r''''`` is
proportional to the body moment (the seed calls the control ``M_i``).  The
chain is kept in these normalised (derivative) units; see
:func:`attitude_from_chain` for the angles.

Arrays are vectorised: a team state is ``(..., 4)`` with any leading dims,
e.g. ``(n_agents, n_axes, 4)``; the input is ``(...)`` broadcast against it.

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "STATE_SIZE",
    "B_CONVENTIONS",
    "STANDARD_GRAVITY",
    "BConvention",
    "discrete_matrices",
    "step",
    "rollout",
    "constant_input_solution",
    "attitude_from_chain",
    "Chain4Model",
]

STATE_SIZE: int = 4
STANDARD_GRAVITY: float = 9.80665  # m/s^2
BConvention = Literal["zoh", "report"]
#: ``"zoh"``: exact zero-order hold, last entry dt (default); ``"report"``: the seed's printed dt/2.
B_CONVENTIONS: tuple[str, ...] = ("zoh", "report")


def _check_dt(dt: float) -> float:
    v = float(dt)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"sampling time dt must be finite and > 0 s, got {dt!r}")
    return v


def discrete_matrices(dt: float, b_convention: BConvention = "zoh") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A_bar (4, 4), B_bar (4,))`` of seed 001 eq. (3) for step ``dt`` (read-only arrays).

    Args:
        dt: sampling time, s (> 0).
        b_convention: ``"zoh"`` (exact, last entry ``dt``) or ``"report"``
            (the seed's printed ``dt/2``); see the module docstring.
    """
    h = _check_dt(dt)
    if b_convention not in B_CONVENTIONS:
        raise ValueError(f"b_convention must be one of {B_CONVENTIONS}, got {b_convention!r}")
    a = np.array(
        [
            [1.0, h, h * h / 2.0, h**3 / 6.0],
            [0.0, 1.0, h, h * h / 2.0],
            [0.0, 0.0, 1.0, h],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    b = np.array([h**4 / 24.0, h**3 / 6.0, h * h / 2.0, h if b_convention == "zoh" else h / 2.0])
    a.setflags(write=False)
    b.setflags(write=False)
    return a, b


def step(X: ArrayLike, u: ArrayLike, dt: float, b_convention: BConvention = "zoh") -> NDArray[np.float64]:
    """One step ``X A_bar^T + u B_bar`` for a batch of chains.

    Args:
        X: (..., 4) states ``[r, r', r'', r''']``.
        u: input ``r''''`` held over the step, shape broadcastable to ``X.shape[:-1]``.
        dt: step, s.  b_convention: see :func:`discrete_matrices`.

    Returns:
        (..., 4) next states (new array).
    """
    x = np.asarray(X, dtype=float)
    if x.ndim < 1 or x.shape[-1] != STATE_SIZE:
        raise ValueError(f"X must have shape (..., 4), got {x.shape}")
    a, b = discrete_matrices(dt, b_convention)
    uu = np.broadcast_to(np.asarray(u, dtype=float), x.shape[:-1])
    return x @ a.T + uu[..., None] * b


def rollout(X0: ArrayLike, U: ArrayLike, dt: float, b_convention: BConvention = "zoh") -> NDArray[np.float64]:
    """States over a sequence of inputs.

    Args:
        X0: (..., 4) initial states.
        U: (steps, ...) inputs, each broadcastable to ``X0.shape[:-1]``.

    Returns:
        (steps + 1, ..., 4): ``X0`` then the state after each input.
    """
    x = np.asarray(X0, dtype=float)
    uu = np.asarray(U, dtype=float)
    if uu.ndim < 1:
        raise ValueError(f"U must have a leading steps dimension, got shape {uu.shape}")
    a, b = discrete_matrices(dt, b_convention)
    out = np.empty((uu.shape[0] + 1, *x.shape))
    out[0] = x
    for k in range(uu.shape[0]):
        out[k + 1] = out[k] @ a.T + np.broadcast_to(uu[k], x.shape[:-1])[..., None] * b
    return out


def constant_input_solution(X0: ArrayLike, u: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Continuous solution of ``r'''' = u`` (u constant) at times ``t`` (closed form).

    ``r(t) = r0 + r0' t + r0'' t^2/2 + r0''' t^3/6 + u t^4/24`` and its three
    derivatives.  Used to check the exactness of the ZOH step.

    Args:
        X0: (..., 4) initial states.  u: constant input, broadcastable to ``X0.shape[:-1]``.
        t: scalar or (T,) times, s (>= 0).

    Returns:
        (..., 4) for scalar ``t``, else (T, ..., 4).
    """
    x = np.asarray(X0, dtype=float)
    if x.ndim < 1 or x.shape[-1] != STATE_SIZE:
        raise ValueError(f"X0 must have shape (..., 4), got {x.shape}")
    uu = np.broadcast_to(np.asarray(u, dtype=float), x.shape[:-1])
    tt = np.asarray(t, dtype=float)
    scalar = tt.ndim == 0
    tt = tt.reshape((-1,) + (1,) * (x.ndim - 1))
    r, v, a, j = (x[..., i] for i in range(4))
    out = np.stack(
        [
            r + v * tt + a * tt**2 / 2.0 + j * tt**3 / 6.0 + uu * tt**4 / 24.0,
            v + a * tt + j * tt**2 / 2.0 + uu * tt**3 / 6.0,
            a + j * tt + uu * tt**2 / 2.0,
            j + uu * tt,
        ],
        axis=-1,
    )
    return out[0] if scalar else out


def attitude_from_chain(X: ArrayLike, g: float = STANDARD_GRAVITY) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tilt angle and tilt rate that produce the chain's ``r''`` and ``r'''``.

    ``r'' = g tan(theta)``  ->  ``theta = atan(r''/g)``, ``theta' = r''' / (g (1 + (r''/g)^2))``
    (the small-angle model of the seed is ``theta ~ r''/g``, ``theta' ~ r'''/g``).

    Returns:
        (theta, theta_dot), rad and rad/s, shape ``X.shape[:-1]``.
    """
    x = np.asarray(X, dtype=float)
    gg = float(g)
    ratio = x[..., 2] / gg
    return np.arctan(ratio), x[..., 3] / (gg * (1.0 + ratio * ratio))


@dataclass(frozen=True)
class Chain4Model:
    """The discrete chain for a fixed ``dt`` (matrices built once).

    Attributes:
        dt: sampling time, s (> 0).
        b_convention: ``"zoh"`` (exact, default) or ``"report"`` (seed's dt/2).
        A: (4, 4) ``A_bar`` (read-only, derived).  B: (4,) ``B_bar`` (read-only, derived).
    """

    dt: float = 0.2
    b_convention: BConvention = "zoh"
    A: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    B: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", _check_dt(self.dt))
        a, b = discrete_matrices(self.dt, self.b_convention)
        object.__setattr__(self, "A", a)
        object.__setattr__(self, "B", b)

    def step(self, X: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """One step for a batch ``(..., 4)``; see :func:`step`."""
        x = np.asarray(X, dtype=float)
        if x.ndim < 1 or x.shape[-1] != STATE_SIZE:
            raise ValueError(f"X must have shape (..., 4), got {x.shape}")
        uu = np.broadcast_to(np.asarray(u, dtype=float), x.shape[:-1])
        return x @ self.A.T + uu[..., None] * self.B

    def rollout(self, X0: ArrayLike, U: ArrayLike) -> NDArray[np.float64]:
        """(steps + 1, ..., 4) states; see :func:`rollout`."""
        return rollout(X0, U, self.dt, self.b_convention)
