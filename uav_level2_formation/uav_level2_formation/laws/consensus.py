"""Leader-follower consensus formation on the 4th-order UAV model (seed 001, ARCHITECTURE.md §6.2).

Source: seed 001 ("Analysis of 4th Order UAV Multi-agent Systems", a course
report on Kuriki & Namerikawa's consensus formation).  Its text extraction
lost most equations; ARCHITECTURE.md §6.2 restates them, and this module
documents every number it takes from the seed and how it was read.

Model (seed 001 Sec. II, eqs. (1)-(3)).  Per horizontal axis each UAV is the
chain ``X = [r, r', r'', r''']`` (position, velocity, attitude angle ~
acceleration, angular rate ~ jerk) with ``X(k+1) = A_bar X(k) + B_bar u(k)``,
``B_bar = [dt^4/24, dt^3/6, dt^2/2, dt]^T``.  The seed prints ``dt/2`` as the
last entry; we use the exact zero-order-hold value ``dt`` (ARCHITECTURE.md
§6.2).  Only that reading makes the seed's sampling outcomes true: with it the
Fig. 5 lattice is unstable at Td = 0.2 s and beta = [1, 5, 20, 3] fails at
dt = 0.3 s (Sec. III-B-ii), with ``dt/2`` both would be stable
(``b_convention="report"`` keeps the literal value for comparison).  The
matrices are the same as ``uav_sim_bridge.models.chain4`` (built here too,
because level 2 must not depend on the simulator package; a unit test
checks that they agree).

Control law (seed 001 Sec. II, "Control Law for each agent").  Followers
``i = 1..N``, leader = agent ``N+1`` (last row/column of the adjacency):

    u_i = - sum_{j=1}^{N+1} a_ij sum_{k=0}^{3} beta_k (rhat_i^(k) - rhat_j^(k)),
    rhat = r - delta                                   (delta = formation offset)

``a_ij > 0`` means "i listens to j".  Per axis this is ``u = -(L s)[:N]`` with
``s_i = sum_k beta_k rhat_i^(k)`` and ``L`` the Laplacian of the lattice.

Gain conditions (seed 001 Sec. II, "Constraints on Tuning Parameters"; the
seed prints only ``beta_k > 0`` and ``lambda_min > beta1^2 / (beta1 beta2
beta3 - beta0 beta3^2)``).  With ``H = L_followers + diag(a_i,N+1)`` the
error dynamics decouple per eigenvalue ``lambda`` of ``H`` into
``s^4 + lambda beta3 s^3 + lambda beta2 s^2 + lambda beta1 s + lambda beta0``.
Routh-Hurwitz for real ``lambda`` gives ``beta_k > 0`` and

    lambda_min > max(beta1 / (beta2 beta3), beta1^2 / (beta1 beta2 beta3 - beta0 beta3^2))

(the first term is the missing second Routh row; the second is the seed's).
For a directed lattice with complex ``lambda`` the roots of that polynomial
are checked directly.  The sampled loop needs more: the spectral radius of
``A_bar - lambda B_bar beta^T`` must be < 1 for every ``lambda`` (the team
closed loop ``I (x) A_bar - H (x) B_bar beta^T`` is block-triangular in a
Schur basis of ``H``).  Large ``lambda`` (high in-degree) and long ``dt``
break it -- seed 001 Sec. III-A-ii (erratic UAV1) and III-B-ii (dt = 0.3 s).
:func:`validate_spec` checks all of it and says which condition failed, by
how much.

Numbers read from the seed (the extraction lost the figures themselves):

* ``DEFAULT_BETA = (1, 5, 20, 3)``: Plot 7 "Beta = [1,5,20,3]" is called the
  default values (Sec. III-C-a-i); Plot 8 (beta2 = 10) converges faster,
  Plot 9 (beta2 = 3) is wiggly, Plot 10 (beta1 = 1) slow, Plot 11 (beta1 = 0)
  never converges.
* ``DEFAULT_DT = 0.2``: "Sampling time of the model (Td) = 0.2" (Sec. III-B-i).
* Lattices (5 x 5, agent 5 = leader), see :data:`SEED_LATTICES`.  The
  captions are offset against the running text (the text's "Fig 3"
  behaviour sits under the caption "Fig5", the "Fig 4" chain under "Fig6");
  we key them by their printed caption, as the issue does.  "fig5" and
  "fig8" print a 6-entry last row -- a typo for the 5 zeros of the leader's
  row.  "fig5" is also the lattice of the Sec. IV modification figure, which
  is what makes the leader-connected option fix it.

Leader-connected option (seed 001 Sec. IV, "Algorithm modification"): a
follower with a direct link to the leader discards the information of the
other nodes (its row keeps only the leader entry).

Framework (seed 001 Sec. VII): N followers and one leader with generated
start and slot positions, :func:`generate_framework`.

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import GuidanceOutput, LawInput, Neighbors, Prepared, SpecView, member_index

__all__ = [
    "LAW_NAME",
    "DEFAULT_BETA",
    "DEFAULT_DT",
    "SEED_LATTICES",
    "seed_lattice",
    "chain_matrices",
    "ConsensusParams",
    "ConditionCheck",
    "ValidationResult",
    "InvalidFormationSpec",
    "validate_spec",
    "sampled_spectral_radius",
    "continuous_max_real_part",
    "routh_hurwitz_lambda_bound",
    "max_stable_dt",
    "stable_lambda_interval",
    "team_control",
    "SimulationResult",
    "simulate",
    "Framework",
    "generate_framework",
    "ConsensusAgentParams",
    "ConsensusLaw",
]

LAW_NAME: str = "consensus_4th_order"  # uav_team_msgs/FormationSpec.LAW_CONSENSUS
DEFAULT_BETA: tuple[float, float, float, float] = (1.0, 5.0, 20.0, 3.0)  # seed 001 Plot 7 ("default values")
DEFAULT_DT: float = 0.2  # s, seed 001 Sec. III-B-i ("Td = 0.2")
# Limits of the validator (parameters of ConsensusParams; issue 13): a formation that needs more than
# 5 tau = 20 minutes to form up, or amplifies an initial error more than 100-fold, is refused by default.
DEFAULT_MAX_TIME_CONSTANT: float = 240.0  # s
DEFAULT_MAX_TRANSIENT_GROWTH: float = 100.0
BConvention = Literal["zoh", "report"]
_B_CONVENTIONS: tuple[str, ...] = ("zoh", "report")
_IMAG_TOL = 1e-9

#: Seed 001 lattices, a_ij (i listens to j), agents 1..4 followers, 5 = leader.
SEED_LATTICES: Mapping[str, tuple[tuple[float, ...], ...]] = MappingProxyType(
    {
        # Caption "Fig2" (Sec. III-A-i): chains 1->2->L and 3->4->L; "successful formation following".
        "fig2": ((0, 1, 0, 0, 0), (0, 0, 0, 0, 1), (0, 0, 0, 1, 0), (0, 0, 0, 0, 1), (0, 0, 0, 0, 0)),
        # Caption "Fig5" (Sec. III-A-ii, text "Fig3"; and the Sec. IV figure): UAV1 listens to every
        # other agent, 2->3->4->L; UAV1 "performs erratically".  Printed last row has 6 zeros (typo).
        "fig5": ((0, 1, 1, 1, 1), (0, 0, 1, 0, 0), (0, 0, 0, 1, 0), (0, 0, 0, 0, 1), (0, 0, 0, 0, 0)),
        # Caption "Fig6" (Sec. III-A-iii, text "Fig4"): spanning path 1->2->3->4->L; the far end oscillates.
        "fig6": ((0, 1, 0, 0, 0), (0, 0, 1, 0, 0), (0, 0, 0, 1, 0), (0, 0, 0, 0, 1), (0, 0, 0, 0, 0)),
        # Caption "Fig8" (Sec. III-A-iii): the path with the end agent also linked to agent 3 (6-zero row typo).
        "fig8": ((0, 1, 1, 0, 0), (0, 0, 1, 0, 0), (0, 0, 0, 1, 0), (0, 0, 0, 0, 1), (0, 0, 0, 0, 0)),
    }
)


def seed_lattice(name: str) -> NDArray[np.float64]:
    """A new (5, 5) array of one of :data:`SEED_LATTICES` ("fig2", "fig5", "fig6", "fig8")."""
    try:
        return np.array(SEED_LATTICES[name], dtype=float)
    except KeyError:
        raise ValueError(f"unknown seed lattice {name!r}; known: {sorted(SEED_LATTICES)}") from None


def chain_matrices(dt: float, b_convention: BConvention = "zoh") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A_bar (4, 4), B_bar (4,))`` of seed 001 eq. (3) (same as ``uav_sim_bridge.models.chain4``)."""
    h = float(dt)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"sampling time dt must be finite and > 0 s, got {dt!r}")
    if b_convention not in _B_CONVENTIONS:
        raise ValueError(f"b_convention must be one of {_B_CONVENTIONS}, got {b_convention!r}")
    a = np.array(
        [[1.0, h, h * h / 2, h**3 / 6], [0.0, 1.0, h, h * h / 2], [0.0, 0.0, 1.0, h], [0.0, 0.0, 0.0, 1.0]],
    )
    b = np.array([h**4 / 24, h**3 / 6, h * h / 2, h if b_convention == "zoh" else h / 2])
    a.setflags(write=False)
    b.setflags(write=False)
    return a, b


def _read_only(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _beta_tuple(beta: ArrayLike) -> tuple[float, float, float, float]:
    b = np.asarray(beta, dtype=float).reshape(-1)
    if b.shape != (4,) or not np.all(np.isfinite(b)):
        raise ValueError(f"beta must be 4 finite gains [beta0, beta1, beta2, beta3], got {beta!r}")
    return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


# ---------------------------------------------------------------------------------------------- spec
@dataclass(frozen=True, eq=False)
class ConsensusParams:
    """A consensus formation spec (the static part of a FormationSpec for this law).

    Attributes:
        adjacency: (N+1, N+1) weights ``a_ij >= 0`` (i listens to j), followers
            first, the leader last; zero diagonal, zero leader row (the leader
            listens to nobody).  Use :meth:`from_follower_adjacency` to build
            it from an (N, N) follower block and the (N,) leader column.
        beta: ``(beta0, beta1, beta2, beta3)`` weights of ``[r, r', r'', r''']``
            (finite; positivity is a :func:`validate_spec` condition, so a
            bad spec can still be built, reported and force-simulated).
        dt: sampling time of the law, s (> 0).
        offsets: (N+1, d) formation offsets ``delta``, m, d in 1..3 axes
            (``None``: zeros, d = 2).  (N, d) is accepted (one per follower,
            as in FormationSpec.offsets) and gets a zero leader row.
        leader_connected_option: seed 001 Sec. IV modification.
        agent_ids: N+1 ids, followers then leader (default ``uav1..uav{N+1}``,
            the leader being agent N+1 as in the seed).
        altitude: altitude the law asks to hold, m (NaN = current).
        b_convention: ``"zoh"`` (exact, default) or ``"report"`` (seed's dt/2).
    """

    adjacency: NDArray[np.float64]
    beta: tuple[float, float, float, float] = DEFAULT_BETA
    dt: float = DEFAULT_DT
    offsets: NDArray[np.float64] | None = None
    leader_connected_option: bool = False
    agent_ids: tuple[str, ...] = ()
    altitude: float = math.nan
    b_convention: BConvention = "zoh"
    max_time_constant: float = DEFAULT_MAX_TIME_CONSTANT
    max_transient_growth: float = DEFAULT_MAX_TRANSIENT_GROWTH
    min_stability_margin: float = 0.0
    limit_policy: str = "refuse"
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s = object.__setattr__
        a = np.array(self.adjacency, dtype=float)
        if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] < 2:
            raise ValueError(f"adjacency must be a square (N+1, N+1) matrix with N >= 1, got shape {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < 0.0):
            raise ValueError("adjacency weights must be finite and >= 0")
        if np.any(np.diag(a) != 0.0):
            raise ValueError(f"adjacency diagonal must be zero (no self-loops), got {np.diag(a).tolist()}")
        if np.any(a[-1] != 0.0):
            raise ValueError(f"the leader (last row) must listen to nobody, got row {a[-1].tolist()}")
        s(self, "adjacency", _read_only(a))
        n1 = a.shape[0]
        s(self, "beta", _beta_tuple(self.beta))
        dt = float(self.dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 s, got {self.dt!r}")
        s(self, "dt", dt)
        off = np.zeros((n1, 2)) if self.offsets is None else np.array(self.offsets, dtype=float)
        if off.ndim == 1:
            off = off[:, None]
        if off.ndim != 2 or off.shape[0] not in (n1 - 1, n1) or not 1 <= off.shape[1] <= 3:
            raise ValueError(f"offsets must be (N+1, d) or (N, d) with d in 1..3, N+1 = {n1}; got shape {off.shape}")
        if off.shape[0] == n1 - 1:
            off = np.vstack([off, np.zeros((1, off.shape[1]))])
        if not np.all(np.isfinite(off)):
            raise ValueError("offsets must be finite")
        s(self, "offsets", _read_only(off))
        s(self, "leader_connected_option", bool(self.leader_connected_option))
        ids = tuple(str(i) for i in self.agent_ids) or tuple(f"uav{i + 1}" for i in range(n1))
        if len(ids) != n1 or len(set(ids)) != n1:
            raise ValueError(f"agent_ids must be {n1} unique ids (followers then leader), got {ids}")
        s(self, "agent_ids", ids)
        s(self, "altitude", float(self.altitude))
        if self.b_convention not in _B_CONVENTIONS:
            raise ValueError(f"b_convention must be one of {_B_CONVENTIONS}, got {self.b_convention!r}")
        for name, lo in (("max_time_constant", 0.0), ("max_transient_growth", 1.0)):
            val = float(getattr(self, name))
            if math.isnan(val) or val <= lo:
                raise ValueError(f"{name} must be > {lo:g} (inf = no limit), got {getattr(self, name)!r}")
            s(self, name, val)
        m = float(self.min_stability_margin)
        if not (math.isfinite(m) and 0.0 <= m < 1.0):
            raise ValueError(f"min_stability_margin must be in [0, 1), got {self.min_stability_margin!r}")
        s(self, "min_stability_margin", m)
        if self.limit_policy not in ("refuse", "warn"):
            raise ValueError(f"limit_policy must be 'refuse' or 'warn', got {self.limit_policy!r}")

    # -- construction
    @classmethod
    def from_follower_adjacency(
        cls, follower_adjacency: ArrayLike, leader_column: ArrayLike, **kwargs: Any
    ) -> ConsensusParams:
        """Build from the (N, N) follower block and the (N,) ``a_i,leader`` column."""
        af = np.asarray(follower_adjacency, dtype=float)
        b = np.asarray(leader_column, dtype=float).reshape(-1)
        if af.ndim != 2 or af.shape[0] != af.shape[1] or b.shape != (af.shape[0],):
            raise ValueError(f"need an (N, N) follower adjacency and an (N,) leader column, got {af.shape}, {b.shape}")
        n = af.shape[0]
        a = np.zeros((n + 1, n + 1))
        a[:n, :n] = af
        a[:n, n] = b
        return cls(adjacency=a, **kwargs)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ConsensusParams:
        """Build from a FormationSpec-like mapping.

        Keys: ``adjacency`` ((n, n) nested, or flat with ``adjacency_size``),
        ``beta`` (4 values) or ``beta0``..``beta3``, ``dt``, ``offsets``,
        ``leader_connected_option``, ``agent_ids`` or ``members`` + ``leader``,
        ``altitude``, ``b_convention``.  Unknown keys are rejected.
        """
        known = {
            "adjacency",
            "adjacency_size",
            "beta",
            "beta0",
            "beta1",
            "beta2",
            "beta3",
            "dt",
            "offsets",
            "leader_connected_option",
            "agent_ids",
            "members",
            "leader",
            "altitude",
            "b_convention",
            "max_time_constant",
            "max_transient_growth",
            "min_stability_margin",
            "limit_policy",
        }
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown consensus parameter(s) {unknown}; expected a subset of {sorted(known)}")
        if "adjacency" not in values:
            raise ValueError("consensus spec needs an 'adjacency'")
        a = np.asarray(values["adjacency"], dtype=float)
        if a.ndim == 1:
            n = int(values.get("adjacency_size", round(math.sqrt(a.size))))
            if n * n != a.size:
                raise ValueError(f"flat adjacency of {a.size} entries is not {n} x {n}")
            a = a.reshape(n, n)
        kw: dict[str, Any] = {"adjacency": a}
        split = [f"beta{k}" for k in range(4)]
        if "beta" in values:
            if any(k in values for k in split):
                raise ValueError("give either 'beta' or 'beta0'..'beta3', not both")
            kw["beta"] = values["beta"]
        elif any(k in values for k in split):
            missing = [k for k in split if k not in values]
            if missing:
                raise ValueError(f"missing gain(s) {missing}")
            kw["beta"] = tuple(float(values[k]) for k in split)
        for key in (
            "dt",
            "offsets",
            "leader_connected_option",
            "altitude",
            "b_convention",
            "max_time_constant",
            "max_transient_growth",
            "min_stability_margin",
            "limit_policy",
        ):
            if key in values:
                kw[key] = values[key]
        if "agent_ids" in values:
            kw["agent_ids"] = tuple(values["agent_ids"])
        elif "members" in values:
            members = tuple(str(m) for m in values["members"])
            leader = str(values.get("leader", ""))
            kw["agent_ids"] = (*members, leader) if leader else members
        return cls(**kw)

    # -- derived quantities
    @property
    def n_followers(self) -> int:
        """N."""
        return int(self.adjacency.shape[0] - 1)

    @property
    def n_axes(self) -> int:
        """Number of axes d (columns of ``offsets``)."""
        assert self.offsets is not None
        return int(self.offsets.shape[1])

    @property
    def leader_id(self) -> str:
        """Id of the leader (agent N+1)."""
        return self.agent_ids[-1]

    def effective_adjacency(self) -> NDArray[np.float64]:
        """The adjacency the law uses: with the Sec. IV option, rows linked to the leader keep only that link."""
        a = self.adjacency.copy()
        if self.leader_connected_option:
            rows = a[:-1, -1] > 0.0
            a[:-1][rows, :-1] = 0.0
        return _read_only(a)

    def laplacian(self) -> NDArray[np.float64]:
        """(N+1, N+1) ``diag(row sums) - A`` of :meth:`effective_adjacency`."""
        a = self.effective_adjacency()
        return _read_only(np.diag(a.sum(axis=1)) - a)

    def interaction_matrix(self) -> NDArray[np.float64]:
        """``H = L_followers + diag(a_i,leader)`` (N, N), i.e. the follower block of :meth:`laplacian`."""
        return _read_only(self.laplacian()[:-1, :-1].copy())

    def chain_matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A_bar, B_bar)`` for ``dt`` and ``b_convention``."""
        return chain_matrices(self.dt, self.b_convention)

    @property
    def validation(self) -> ValidationResult:
        """:func:`validate_spec` of this spec (computed once, cached on the instance)."""
        if "validation" not in self._cache:
            self._cache["validation"] = validate_spec(self)
        return self._cache["validation"]

    def with_changes(self, **changes: Any) -> ConsensusParams:
        """A copy with some fields replaced (re-validated on use)."""
        kw = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        kw.update(changes)
        return ConsensusParams(**kw)


# ---------------------------------------------------------------------------------------------- validation
@dataclass(frozen=True)
class ConditionCheck:
    """One evaluated gain / stability condition.

    ``margin`` is signed: > 0 means satisfied with that much room, <= 0 means
    violated by ``-margin`` (for "value > bound" conditions ``value - bound``,
    for "value < bound" ones ``bound - value``).
    """

    condition: str
    value: float
    bound: float
    margin: float
    passed: bool
    message: str


@dataclass(frozen=True, eq=False)
class ValidationResult:
    """Outcome of :func:`validate_spec`.

    Attributes:
        ok: every condition passed.
        failures: the checks that failed (empty when ok).
        checks: every condition evaluated, in order.
        eigenvalues: (N,) complex eigenvalues ``lambda`` of H (sorted by real part).
        spectral_radii: (N,) spectral radius of ``A_bar - lambda B_bar beta^T`` per lambda.
        continuous_max_real: (N,) largest real part of the roots of
            ``s^4 + lambda (beta3 s^3 + beta2 s^2 + beta1 s + beta0)`` per lambda.
        lambda_min: smallest real eigenvalue (NaN if none is real).
        lambda_bound: ``max(beta1/(beta2 beta3), beta1^2/(beta1 beta2 beta3 - beta0 beta3^2))``
            (inf when no lambda can satisfy it).
        dt: sampling time checked, s.
        stability_margin: ``1 - rho`` (rho = max spectral radius; <= 0: unstable).
        time_constant: ``-dt / ln(rho)``, s: the slowest error mode decays like
            ``e^{-t / tau}`` (inf for rho >= 1).
        transient_growth: largest gain from the followers' initial position
            errors (at rest) to their position errors k steps later,
            ``max_k ||C M^k E||_2`` with ``M = I (x) A_bar - H (x) B_bar beta^T``
            (one axis), over k up to ``10 tau``: how much the non-normal
            coupling amplifies a position error before it decays (inf if unstable).
        transient_bound: a guaranteed bound ``sup_k ||M^k||_2 <= sqrt(cond P)``
            from the discrete Lyapunov equation ``M^T P M - P = -I`` (inf if
            unstable; conservative, often much larger than the measured growth).
        warnings: limit checks that failed under ``limit_policy='warn'``
            (the spec is accepted; the message carries the numbers).
    """

    ok: bool
    failures: tuple[ConditionCheck, ...]
    checks: tuple[ConditionCheck, ...]
    eigenvalues: NDArray[np.complex128]
    spectral_radii: NDArray[np.float64]
    continuous_max_real: NDArray[np.float64]
    lambda_min: float
    lambda_bound: float
    dt: float
    stability_margin: float = math.nan
    time_constant: float = math.nan
    transient_growth: float = math.nan
    transient_bound: float = math.nan
    warnings: tuple[ConditionCheck, ...] = ()

    @property
    def figures(self) -> str:
        """``margin 1 - rho = ..., tau = ... s, transient growth ... (bound ...)``: the numbers of every verdict."""
        return (
            f"margin 1 - rho = {self.stability_margin:.4g}, time constant -dt/ln(rho) = {self.time_constant:.4g} s, "
            f"transient growth of a position error {self.transient_growth:.4g} (Lyapunov bound {self.transient_bound:.4g})"
        )

    def message(self) -> str:
        """The failures ("ok" when there is none), then the warnings, then :attr:`figures`."""
        parts = ["ok" if self.ok else "; ".join(f.message for f in self.failures)]
        if self.warnings:
            parts.append("WARNING: " + "; ".join(w.message for w in self.warnings))
        parts.append(self.figures)
        return " | ".join(parts)

    def check(self, condition: str) -> ConditionCheck:
        """The check called ``condition`` (KeyError if it was not evaluated)."""
        for c in self.checks:
            if c.condition == condition:
                return c
        raise KeyError(condition)


class InvalidFormationSpec(ValueError):
    """A consensus spec that fails :func:`validate_spec`; ``result`` holds the details."""

    def __init__(self, result: ValidationResult) -> None:
        super().__init__(f"invalid consensus formation spec: {result.message()}")
        self.result = result


def _fmt_beta(beta: Sequence[float]) -> str:
    return "[" + ", ".join(f"{b:g}" for b in beta) + "]"


def _fmt_lam(lam: complex) -> str:
    return f"{lam.real:.4g}" if abs(lam.imag) <= _IMAG_TOL * max(1.0, abs(lam)) else f"{lam.real:.4g}{lam.imag:+.4g}j"


def sampled_spectral_radius(
    beta: ArrayLike, lam: ArrayLike, dt: float, b_convention: BConvention = "zoh"
) -> NDArray[np.float64]:
    """Spectral radius of ``A_bar - lambda B_bar beta^T`` for each ``lambda`` (any shape, complex allowed)."""
    b = np.asarray(_beta_tuple(beta))
    lam_a = np.asarray(lam, dtype=complex)
    a, bb = chain_matrices(dt, b_convention)
    m = a[None, :, :] - lam_a.reshape(-1)[:, None, None] * np.outer(bb, b)[None, :, :]
    return np.abs(np.linalg.eigvals(m)).max(axis=-1).reshape(lam_a.shape)


def continuous_max_real_part(beta: ArrayLike, lam: ArrayLike) -> NDArray[np.float64]:
    """Largest real part of the roots of ``s^4 + lam b3 s^3 + lam b2 s^2 + lam b1 s + lam b0`` per lambda."""
    b = np.asarray(_beta_tuple(beta))
    lam_a = np.asarray(lam, dtype=complex).reshape(-1)
    comp = np.zeros((lam_a.size, 4, 4), dtype=complex)
    comp[:, 1:, :3] = np.eye(3)
    comp[:, 0, :] = -lam_a[:, None] * b[::-1][None, :]  # first row: -[c3, c2, c1, c0]
    return np.linalg.eigvals(comp).real.max(axis=-1).reshape(np.shape(lam))


def routh_hurwitz_lambda_bound(beta: ArrayLike) -> tuple[float, float]:
    """``(beta1/(beta2 beta3), beta1^2/(beta1 beta2 beta3 - beta0 beta3^2))``; inf where no lambda works."""
    b0, b1, b2, b3 = _beta_tuple(beta)
    first = b1 / (b2 * b3) if b2 * b3 > 0.0 else math.inf
    det = b1 * b2 * b3 - b0 * b3 * b3
    second = b1 * b1 / det if det > 0.0 else math.inf
    return first, second


def _first_crossing(f: Callable[[float], float], stable: float, grid: NDArray[np.float64]) -> float:
    """Smallest x on ``grid`` with f(x) >= 1, refined by bisection from the last stable point; inf if none.

    ``stable`` is a point known (or taken) to have f < 1, below ``grid[0]``.
    """
    prev = float(stable)
    for x in grid:
        if f(float(x)) >= 1.0:
            a, b = prev, float(x)
            for _ in range(60):
                mid = 0.5 * (a + b)
                a, b = (a, mid) if f(mid) >= 1.0 else (mid, b)
            return a
        prev = float(x)
    return math.inf


def max_stable_dt(
    beta: ArrayLike, lam: complex, b_convention: BConvention = "zoh", dt_max: float = 2.0, n_grid: int = 400
) -> float:
    """Largest dt (first crossing, from dt -> 0) keeping ``rho(A_bar - lam B_bar beta^T) < 1``.

    0 when the continuous loop is already unstable for this lambda; inf when
    it stays stable up to ``dt_max``.
    """
    b = _beta_tuple(beta)
    if continuous_max_real_part(b, lam) >= 0.0:
        return 0.0

    def rho(dt: float) -> float:
        return float(sampled_spectral_radius(b, lam, dt, b_convention))

    return _first_crossing(rho, 0.0, np.linspace(dt_max / n_grid, dt_max, n_grid))


def stable_lambda_interval(
    beta: ArrayLike,
    dt: float,
    b_convention: BConvention = "zoh",
    lam_range: tuple[float, float] = (1e-3, 1e3),
    n_grid: int = 600,
) -> tuple[float, float]:
    """Real lambdas ``(lo, hi)`` for which the sampled loop is stable at ``dt`` (NaNs if none on the range).

    Scans a geometric grid over ``lam_range`` and refines both ends of the
    widest stable run by bisection; ``hi = inf`` when it reaches the top of
    the range.  High-degree nodes (large lambda) leave it at the top.
    """
    b = _beta_tuple(beta)
    grid = np.geomspace(lam_range[0], lam_range[1], n_grid)
    stable = sampled_spectral_radius(b, grid, dt, b_convention) < 1.0
    if not stable.any():
        return math.nan, math.nan
    edges = np.flatnonzero(np.diff(np.concatenate([[0], stable.astype(int), [0]])))
    runs = edges.reshape(-1, 2)  # [start, stop) of each stable run
    i0, i1 = runs[int(np.argmax(runs[:, 1] - runs[:, 0]))]

    def is_stable(lam: float) -> bool:
        return bool(sampled_spectral_radius(b, lam, dt, b_convention) < 1.0)

    def refine(good: float, bad: float) -> float:
        for _ in range(60):
            mid = math.sqrt(good * bad)
            good, bad = (mid, bad) if is_stable(mid) else (good, mid)
        return good

    lo = float(grid[i0]) if i0 == 0 else refine(float(grid[i0]), float(grid[i0 - 1]))
    hi = math.inf if i1 == n_grid else refine(float(grid[i1 - 1]), float(grid[i1]))
    return lo, hi


def _leader_reachable(a_eff: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(N,) followers with a directed path (along "listens to" links) to the leader."""
    n1 = a_eff.shape[0]
    reach = np.zeros(n1, dtype=bool)
    reach[-1] = True
    link = a_eff > 0.0
    for _ in range(n1):
        new = reach | (link[:, reach].any(axis=1))
        if np.array_equal(new, reach):
            break
        reach = new
    return reach[:-1]


def validate_spec(params: ConsensusParams) -> ValidationResult:
    """Check a consensus spec against the continuous and the sampled gain conditions (ARCHITECTURE.md §6.2).

    Conditions (names as in :attr:`ConditionCheck.condition`):

    * ``beta{k}_positive`` (k = 0..3): ``beta_k > 0``.
    * ``leader_reachable``: every follower has a directed path to the leader
      (value = followers that do, bound = N); otherwise H is singular.
    * ``rh_denominator``: ``beta1 beta2 beta3 - beta0 beta3^2 > 0`` (else no
      lambda satisfies the seed's bound).
    * ``rh_lambda_b1_b2b3``: ``lambda_min > beta1/(beta2 beta3)`` (real lambdas).
    * ``rh_lambda_seed``: ``lambda_min > beta1^2/(beta1 beta2 beta3 - beta0 beta3^2)``
      (real lambdas; the seed's printed condition).
    * ``continuous_roots_complex_lambda`` (only when H has complex eigenvalues):
      max real part of the roots of the characteristic quartic < 0.
    * ``sampled_spectral_radius``: ``max_lambda rho(A_bar - lambda B_bar beta^T) < 1``.

    Each check's message reads ``"<condition> ok|FAILED: <inequality>: value V,
    bound B, margin M"``; a failed sampled check adds the largest stable dt
    for the worst lambda and the stable real-lambda interval at this dt.

    Returns:
        :class:`ValidationResult`; it never raises for a well-formed spec.
    """
    beta = params.beta
    b0, b1, b2, b3 = beta
    n = params.n_followers
    a_eff = params.effective_adjacency()
    h = params.interaction_matrix()
    eig = np.linalg.eigvals(h).astype(complex)
    eig = eig[np.lexsort((eig.imag, eig.real))]
    is_real = np.abs(eig.imag) <= _IMAG_TOL * np.maximum(1.0, np.abs(eig))
    radii = sampled_spectral_radius(beta, eig, params.dt, params.b_convention)
    cont = continuous_max_real_part(beta, eig)
    checks: list[ConditionCheck] = []
    opt = " (leader-connected option on)" if params.leader_connected_option else ""

    def add(
        condition: str, value: float, bound: float, greater: bool, text: str, extra: str = "", strict: bool = True
    ) -> None:
        if greater:
            passed = bool(value > bound if strict else value >= bound)
        else:
            passed = bool(value < bound if strict else value <= bound)
        margin = value - bound if greater else bound - value
        verdict = "ok" if passed else "FAILED"
        msg = f"{condition} {verdict}: {text}: value {value:.6g}, bound {bound:.6g}, margin {margin:+.4g}{extra}"
        checks.append(ConditionCheck(condition, float(value), float(bound), float(margin), passed, msg))

    for k, bk in enumerate(beta):
        add(f"beta{k}_positive", bk, 0.0, True, f"beta{k} > 0")

    reach = _leader_reachable(a_eff)
    lost = [params.agent_ids[i] for i in np.flatnonzero(~reach)]
    add(
        "leader_reachable",
        float(reach.sum()),
        float(n),
        True,
        "followers with a directed path to the leader >= N",
        f" (no path: {', '.join(lost)}; H is singular)" if lost else "",
        strict=False,
    )

    det = b1 * b2 * b3 - b0 * b3 * b3
    add("rh_denominator", det, 0.0, True, f"beta1*beta2*beta3 - beta0*beta3^2 > 0 (beta = {_fmt_beta(beta)})")
    bound1, bound2 = routh_hurwitz_lambda_bound(beta)
    lam_bound = max(bound1, bound2)
    lam_min = float(eig.real[is_real].min()) if is_real.any() else math.nan
    if is_real.any():
        add("rh_lambda_b1_b2b3", lam_min, bound1, True, f"lambda_min > beta1/(beta2*beta3){opt}")
        add(
            "rh_lambda_seed",
            lam_min,
            bound2,
            True,
            f"lambda_min > beta1^2/(beta1*beta2*beta3 - beta0*beta3^2){opt}",
            " (no lambda can satisfy it: the denominator is <= 0)" if math.isinf(bound2) else "",
        )
    if (~is_real).any():
        worst_c = int(np.argmax(np.where(is_real, -np.inf, cont)))
        add(
            "continuous_roots_complex_lambda",
            float(cont[worst_c]),
            0.0,
            False,
            f"max Re(s) of s^4 + lambda*(beta3 s^3 + beta2 s^2 + beta1 s + beta0) < 0 over complex lambda "
            f"(worst lambda = {_fmt_lam(eig[worst_c])}){opt}",
        )

    worst = int(np.argmax(radii))
    rho_max = float(radii[worst])
    extra = ""
    if rho_max >= 1.0:
        hints = []
        dt_lim = max_stable_dt(beta, complex(eig[worst]), params.b_convention)
        if math.isfinite(dt_lim) and dt_lim > 0.0:
            hints.append(f"lambda = {_fmt_lam(eig[worst])} needs dt < {dt_lim:.4g} s")
        lo, hi = stable_lambda_interval(beta, params.dt, params.b_convention)
        if math.isfinite(lo):
            hints.append(f"at dt = {params.dt:g} s real lambda in ({lo:.4g}, {hi:.4g}) are stable")
        else:
            hints.append(f"at dt = {params.dt:g} s no real lambda is stable")
        extra = "; " + "; ".join(hints)
    add(
        "sampled_spectral_radius",
        rho_max,
        1.0,
        False,
        f"max spectral radius of A - lambda*B*beta^T < 1 (worst lambda = {_fmt_lam(eig[worst])}, "
        f"dt = {params.dt:g} s, beta = {_fmt_beta(beta)}{opt})",
        extra,
    )

    margin = 1.0 - rho_max
    tau = -params.dt / math.log(rho_max) if 0.0 < rho_max < 1.0 else (0.0 if rho_max == 0.0 else math.inf)
    growth, bound = transient_growth(params, tau)
    warns: list[ConditionCheck] = []
    if rho_max < 1.0:
        n_before = len(checks)
        if params.min_stability_margin > 0.0:
            add(
                "stability_margin",
                margin,
                params.min_stability_margin,
                True,
                "margin 1 - rho >= min_stability_margin",
                strict=False,
            )
        if math.isfinite(params.max_time_constant):
            add(
                "time_constant",
                tau,
                params.max_time_constant,
                False,
                f"time constant -dt/ln(rho) <= max_time_constant (s; 5 tau = {5.0 * tau:.4g} s to 1 %)",
                strict=False,
            )
        if math.isfinite(params.max_transient_growth):
            add(
                "transient_growth",
                growth,
                params.max_transient_growth,
                False,
                "transient growth of a position error max_k ||C M^k E|| <= max_transient_growth",
                strict=False,
            )
        if params.limit_policy == "warn":
            warns = [c for c in checks[n_before:] if not c.passed]
            checks[n_before:] = [
                c if c.passed else replace(c, passed=True, message=c.message + " (warned)") for c in checks[n_before:]
            ]

    failures = tuple(c for c in checks if not c.passed)
    return ValidationResult(
        ok=not failures,
        failures=failures,
        checks=tuple(checks),
        eigenvalues=_read_only(eig),
        spectral_radii=_read_only(np.asarray(radii, dtype=float)),
        continuous_max_real=_read_only(np.asarray(cont, dtype=float)),
        lambda_min=lam_min,
        lambda_bound=float(lam_bound),
        dt=params.dt,
        stability_margin=float(margin),
        time_constant=float(tau),
        transient_growth=float(growth),
        transient_bound=float(bound),
        warnings=tuple(warns),
    )


def error_dynamics(params: ConsensusParams) -> NDArray[np.float64]:
    """``M = I_N (x) A_bar - H (x) B_bar beta^T`` (4N, 4N): one axis of the followers' sampled error dynamics."""
    a, b = params.chain_matrices()
    h = params.interaction_matrix()
    n = h.shape[0]
    return np.kron(np.eye(n), a) - np.kron(h, np.outer(b, np.asarray(params.beta)))


def transient_growth(params: ConsensusParams, tau: float | None = None, max_steps: int = 5000) -> tuple[float, float]:
    """``(max_k ||C M^k E||_2, sqrt(cond P))`` of :func:`error_dynamics` (inf, inf if not Schur stable).

    ``E`` puts unit position errors (derivatives zero) on the followers, ``C``
    reads their positions.

    The maximum is taken over ``k <= min(max_steps, max(10 tau / dt, 100))``
    (every step up to 200, then every 10th), stopping once the norm is below
    1e-3 of the peak; the Lyapunov bound (``M^T P M - P = -I``) holds for
    every k for the whole state (so for positions too) and is at least the peak.
    """
    m = error_dynamics(params)
    rho = float(np.max(np.abs(np.linalg.eigvals(m)))) if m.size else 0.0
    if not rho < 1.0:
        return math.inf, math.inf
    if tau is None:
        tau = -params.dt / math.log(rho) if rho > 0.0 else 0.0
    horizon = int(min(max_steps, max(100.0, 10.0 * tau / params.dt)))
    n = m.shape[0] // 4
    sel = np.zeros((m.shape[0], n))
    sel[4 * np.arange(n), np.arange(n)] = 1.0  # position errors only, at rest
    peak, p = 1.0, sel.copy()
    for k in range(1, horizon + 1):
        p = m @ p
        if k <= 200 or k % 10 == 0:
            nk = float(np.linalg.norm(p[4 * np.arange(n)], 2))
            peak = max(peak, nk)
            if nk < 1e-3 * peak:
                break
    from scipy.linalg import solve_discrete_lyapunov  # scipy: a project dependency (requirements.txt)

    try:
        pl = solve_discrete_lyapunov(m.T, np.eye(m.shape[0]))
        ev = np.linalg.eigvalsh(0.5 * (pl + pl.T))
        bound = float(math.sqrt(ev[-1] / ev[0])) if ev[0] > 0.0 else math.inf
    except (np.linalg.LinAlgError, ValueError):
        bound = math.inf
    return peak, max(bound, peak)


# ---------------------------------------------------------------------------------------------- team law + simulation
def team_control(params: ConsensusParams, X: ArrayLike) -> NDArray[np.float64]:
    """Seed 001 control law for all followers at once.

    Args:
        params: the spec (its effective adjacency, beta, offsets).
        X: (N+1, d, 4) team state ``[r, r', r'', r''']`` per agent and axis (leader last).

    Returns:
        (N, d) inputs ``u_i = -sum_j a_ij sum_k beta_k (rhat_i^(k) - rhat_j^(k))``.
    """
    x = np.asarray(X, dtype=float)
    n1, d = params.n_followers + 1, params.n_axes
    if x.shape != (n1, d, 4):
        raise ValueError(f"X must have shape (N+1, d, 4) = ({n1}, {d}, 4), got {x.shape}")
    assert params.offsets is not None
    s = x @ np.asarray(params.beta) - params.beta[0] * params.offsets  # (N+1, d): sum_k beta_k rhat^(k)
    return -(params.laplacian() @ s)[:-1]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A team run of :func:`simulate` (arrays read-only).

    Attributes:
        params: the spec simulated.
        validation: its :class:`ValidationResult`.
        forced: True when the spec was invalid and ``force=True`` ran it anyway.
        t: (steps+1,) times, s.
        X: (steps+1, N+1, d, 4) states, leader last (NaN after a numeric overflow).
        U: (steps, N, d) follower inputs.
        errors: (steps+1, N) slot position error ``|(r_i - delta_i) - (r_L - delta_L)|``, m.
        diverged: the run overflowed, or the final max error exceeds 10x the initial one.
    """

    params: ConsensusParams
    validation: ValidationResult
    forced: bool
    t: NDArray[np.float64]
    X: NDArray[np.float64]
    U: NDArray[np.float64]
    errors: NDArray[np.float64]
    diverged: bool

    @property
    def max_error(self) -> NDArray[np.float64]:
        """(steps+1,) largest follower slot error per sample, m."""
        return self.errors.max(axis=1)

    def convergence_time(self, tol: float) -> float | None:
        """First time after which every follower stays within ``tol`` m of its slot; None if never."""
        bad = ~(self.errors <= tol).all(axis=1)  # NaN counts as bad
        if bad[-1]:
            return None
        idx = np.flatnonzero(bad)
        return float(self.t[0] if idx.size == 0 else self.t[idx[-1] + 1])


LeaderTrajectory = NDArray[np.float64] | Callable[[float], ArrayLike] | None


def simulate(
    params: ConsensusParams,
    X0: ArrayLike,
    steps: int,
    leader_trajectory: LeaderTrajectory = None,
    force: bool = False,
) -> SimulationResult:
    """Simulate the team under the consensus law on the exact discrete chain (vectorised over agents/axes).

    Args:
        params: the spec; it must pass :func:`validate_spec` unless ``force``.
        X0: (N+1, d, 4) initial states, or (N+1, d) positions (derivatives zero).
        steps: number of steps of ``params.dt``.
        leader_trajectory: ``None`` -- the leader is a chain with u = 0 from
            its X0 row (constant velocity / acceleration / jerk); an array
            (steps+1, d, 4) of prescribed leader states; or a callable
            ``t -> (d, 4)``.  A prescribed trajectory overrides X0's leader row.
        force: run an invalid spec anyway (e.g. to show it diverging).

    Raises:
        InvalidFormationSpec: the spec is invalid and ``force`` is False.
    """
    val = params.validation
    if not val.ok and not force:
        raise InvalidFormationSpec(val)
    steps = int(steps)
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    n1, d = params.n_followers + 1, params.n_axes
    x0 = np.asarray(X0, dtype=float)
    if x0.shape == (n1, d):
        x0 = np.concatenate([x0[..., None], np.zeros((n1, d, 3))], axis=-1)
    if x0.shape != (n1, d, 4):
        raise ValueError(f"X0 must be (N+1, d, 4) or (N+1, d) with N+1 = {n1}, d = {d}; got {x0.shape}")
    t = np.arange(steps + 1) * params.dt
    if leader_trajectory is None:
        lead = None
    elif callable(leader_trajectory):
        lead = np.array([np.asarray(leader_trajectory(float(tk)), dtype=float) for tk in t])
    else:
        lead = np.asarray(leader_trajectory, dtype=float)
    if lead is not None and lead.shape != (steps + 1, d, 4):
        raise ValueError(f"leader trajectory must be (steps+1, d, 4) = ({steps + 1}, {d}, 4), got {lead.shape}")
    a, b = params.chain_matrices()
    lap = params.laplacian()
    beta = np.asarray(params.beta)
    assert params.offsets is not None
    bias = params.beta[0] * params.offsets
    X = np.full((steps + 1, n1, d, 4), np.nan)
    U = np.full((steps, n1 - 1, d), np.nan)
    X[0] = x0
    if lead is not None:
        X[0, -1] = lead[0]
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            u = -(lap @ (X[k] @ beta - bias))[:-1]
            U[k] = u
            X[k + 1] = X[k] @ a.T
            X[k + 1, :-1] += u[..., None] * b
            if lead is not None:
                X[k + 1, -1] = lead[k + 1]
            if not np.all(np.isfinite(X[k + 1])):
                X[k + 1 :] = np.nan
                break
        pos = X[..., 0] - params.offsets  # (steps+1, N+1, d)
        err = np.linalg.norm(pos[:, :-1] - pos[:, -1:], axis=-1)
    finite = bool(np.all(np.isfinite(err)))
    diverged = (not finite) or bool(err[-1].max() > 10.0 * err[0].max() + 1e-9)
    return SimulationResult(
        params=params,
        validation=val,
        forced=not val.ok,
        t=_read_only(t),
        X=_read_only(X),
        U=_read_only(U),
        errors=_read_only(err),
        diverged=diverged,
    )


# ---------------------------------------------------------------------------------------------- framework
class Framework(NamedTuple):
    """Generated N-follower scenario (seed 001 Sec. VII); unpacks as ``(adjacency, offsets, start_positions)``.

    Attributes:
        adjacency: (N+1, N+1), leader last.
        offsets: (N+1, 2) slot offsets, m (leader 0).
        start_positions: (N+1, 2) start positions, m (leader at the origin).
    """

    adjacency: NDArray[np.float64]
    offsets: NDArray[np.float64]
    start_positions: NDArray[np.float64]

    def params(self, **kwargs: Any) -> ConsensusParams:
        """A :class:`ConsensusParams` of this framework (``beta``, ``dt``, ... as keywords)."""
        return ConsensusParams(adjacency=self.adjacency, offsets=self.offsets, **kwargs)

    def initial_state(self) -> NDArray[np.float64]:
        """(N+1, 2, 4) team state at rest at the start positions."""
        x = np.zeros((*self.start_positions.shape, 4))
        x[..., 0] = self.start_positions
        return x


def generate_framework(
    n_followers: int,
    spacing: float = 5.0,
    seed: int = 0,
    topology: Literal["wedge", "chain", "chain2"] = "wedge",
) -> Framework:
    """Seed 001 Sec. VII framework: N followers + a leader with generated slots and starts.

    Slots (leader at offset 0, moving along +x):

    * ``"wedge"``: a V behind the leader, left wing ``ceil(N/2)`` followers
      at ``(-m s, +m s)``, right wing at ``(-m s, -m s)``, rank m = 1 nearest;
      each wing is a chain listening forward (rank m -> m-1, rank 1 -> leader),
      followers numbered far -> near per wing.  For N = 4 the adjacency is
      exactly the seed's Fig. 2 lattice (1->2->L, 3->4->L), i.e. one link per
      UAV ("single connection", Sec. III-A).
    * ``"chain"``: a trail ``(-(N+1-i) s, 0)``; spanning path 1->2->...->N->L
      (the seed's Fig. 6 lattice for N = 4).
    * ``"chain2"``: the same trail, each follower listening to the next two
      toward the leader (i -> i+1, i+2; N -> L): "2 connections per UAV".

    Starts: the leader at the origin; followers drawn uniformly (``numpy``
    ``default_rng(seed)``, deterministic) in a square around the slots,
    at least ``spacing/2`` apart where possible.

    Args:
        n_followers: N >= 1.  spacing: slot spacing s, m (> 0).  seed: RNG seed.
        topology: see above.
    """
    n = int(n_followers)
    if n < 1:
        raise ValueError(f"n_followers must be >= 1, got {n_followers!r}")
    s = float(spacing)
    if not (math.isfinite(s) and s > 0.0):
        raise ValueError(f"spacing must be finite and > 0 m, got {spacing!r}")
    a = np.zeros((n + 1, n + 1))
    off = np.zeros((n + 1, 2))
    if topology == "wedge":
        left = (n + 1) // 2
        wings = [(rank, 1.0) for rank in range(left, 0, -1)] + [(rank, -1.0) for rank in range(n - left, 0, -1)]
        for idx, (rank, sign) in enumerate(wings):
            off[idx] = (-rank * s, sign * rank * s)
            a[idx, idx + 1 if rank > 1 else n] = 1.0
    elif topology in ("chain", "chain2"):
        i = np.arange(n)
        off[:n, 0] = -(n - i) * s
        a[i, i + 1] = 1.0
        if topology == "chain2":
            j = i[i + 2 <= n]
            a[j, j + 2] = 1.0
    else:
        raise ValueError(f"topology must be 'wedge', 'chain' or 'chain2', got {topology!r}")
    rng = np.random.default_rng(seed)
    lo = off.min(axis=0) - s
    hi = off.max(axis=0) + s
    starts = np.zeros((n + 1, 2))
    placed = [starts[n]]
    for k in range(n):
        cand = rng.uniform(lo, hi)
        for _ in range(1000):
            if min(float(np.linalg.norm(cand - p)) for p in placed) >= 0.5 * s:
                break
            cand = rng.uniform(lo, hi)
        starts[k] = cand
        placed.append(cand)
    return Framework(_read_only(a), _read_only(off), _read_only(starts))


# ---------------------------------------------------------------------------------------------- per-vehicle law
def _higher(value: ArrayLike | None, name: str) -> NDArray[np.float64]:
    h = np.zeros((2, 2)) if value is None else np.array(value, dtype=float)
    if h.shape != (2, 2) or not np.all(np.isfinite(h)):
        raise ValueError(f"{name} must be a finite (2, 2) array [[r''_x, r'''_x], [r''_y, r'''_y]], got {h.shape}")
    return _read_only(h)


@dataclass(frozen=True, eq=False)
class ConsensusAgentParams:
    """What :class:`ConsensusLaw` needs besides :class:`~.base.LawInput` for one follower at one instant.

    LawInput carries positions and velocities (own state and the neighbour
    table).  The chain's higher derivatives ``[r'', r''']`` per horizontal
    axis come from here:

    * ``own_higher``: the vehicle's own, (2, 2) ``[[r''_x, r'''_x], [r''_y, r'''_y]]``.
      A real vehicle provides them from its attitude estimate and gyro
      (``r'' = g tan(theta)``, ``r''' ~ g theta'``, see
      ``uav_sim_bridge.models.chain4.attitude_from_chain``) or from its
      measured acceleration and its derivative.
    * ``neighbor_higher``: id -> (2, 2) for neighbours.  TeamBroadcast carries
      only position/velocity/yaw, so on the current stack these are not
      transmitted: a missing entry counts as zero (exact for neighbours in
      steady, unaccelerated flight; a transient approximation otherwise) and
      is listed in the diagnostics.

    Attributes:
        spec: the formation spec (validated on use).
        self_id: this vehicle's id (one of ``spec.agent_ids``, not the leader).
    """

    spec: ConsensusParams
    self_id: str
    own_higher: NDArray[np.float64] | None = None
    neighbor_higher: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "self_id", str(self.self_id))
        if self.spec.n_axes != 2:
            raise ValueError(f"the per-vehicle law runs on the 2 horizontal axes; spec has {self.spec.n_axes}")
        if self.self_id not in self.spec.agent_ids:
            raise ValueError(f"vehicle {self.self_id!r} is not in the formation {self.spec.agent_ids}")
        if self.self_id == self.spec.leader_id:
            raise ValueError(f"{self.self_id!r} is the leader: it flies its route, not the consensus law")
        s(self, "own_higher", _higher(self.own_higher, "own_higher"))
        nh = {str(k): _higher(v, f"neighbor_higher[{k!r}]") for k, v in self.neighbor_higher.items()}
        s(self, "neighbor_higher", MappingProxyType(nh))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ConsensusAgentParams:
        """``self_id``, ``own_higher``, ``neighbor_higher`` plus the keys of :meth:`ConsensusParams.from_mapping`."""
        v = dict(values)
        if "self_id" not in v:
            raise ValueError("consensus agent parameters need 'self_id'")
        own = v.pop("own_higher", None)
        nb = v.pop("neighbor_higher", {})
        sid = v.pop("self_id")
        return cls(spec=ConsensusParams.from_mapping(v), self_id=sid, own_higher=own, neighbor_higher=nb)


class ConsensusLaw:
    """Per-vehicle :class:`~.base.FormationLaw` for the seed 001 consensus law (mode 'acceleration').

    For follower i it forms ``u_i`` (the chain input ``r''''``) from its own
    state and those of the neighbours it listens to, and maps it to the
    acceleration the chain reaches at the next sample under a zero-order
    hold: ``a_cmd = r'' + dt r''' + (dt^2/2) u`` per horizontal axis (row 3 of
    ``A_bar``, ``B_bar``), z = 0, altitude held at ``spec.altitude``.  The
    vehicle controller tracks it as a tilt command (``theta = atan(a/g)``),
    i.e. the chain's attitude state.  A neighbour the law listens to but that
    is missing from the neighbour table is dropped from the sum (a lost link;
    listed in the diagnostics -- the validated lattice no longer holds then).
    Invalid specs are refused (:class:`InvalidFormationSpec`).  Pass a
    :class:`ConsensusAgentParams` built on one :class:`ConsensusParams` per
    spec: its validation is cached on that instance (a plain mapping is
    converted, and so re-validated, on every call).
    """

    name: str = LAW_NAME

    def prepare(self, spec: SpecView, vehicle_id: str) -> Prepared:
        """The spec check: adjacency over members + leader (leader last), gains beta0..beta3, dt, offsets
        per member, leader_connected_option (seed 001); validated (Routh-Hurwitz and sampled spectral
        radius) before it is accepted.  Runs at the spec's dt.
        """
        if not spec.leader:
            raise ValueError("consensus_4th_order needs a leader (agent N+1)")
        n = len(spec.members) + 1
        if spec.adjacency_size != n or len(spec.adjacency) != n * n:
            raise ValueError(
                f"adjacency must be {n} x {n} over members + leader, got size {spec.adjacency_size} with {len(spec.adjacency)} entries"
            )
        betas = [spec.gains.get(f"beta{k}", math.nan) for k in range(4)]
        if not all(math.isfinite(b) for b in betas):
            raise ValueError("consensus_4th_order needs gains beta0, beta1, beta2, beta3")
        if len(spec.offsets) not in (len(spec.members), n):
            raise ValueError(f"{len(spec.offsets)} offsets for {len(spec.members)} members")
        params = ConsensusParams.from_mapping(
            {
                "adjacency": list(spec.adjacency),
                "adjacency_size": n,
                "beta": betas,
                "dt": spec.dt,
                "offsets": [list(o[:2]) for o in spec.offsets],
                "leader_connected_option": spec.leader_connected_option,
                "members": list(spec.members),
                "leader": spec.leader,
                "altitude": spec.altitude,
            }
        )
        val = params.validation
        if not val.ok:
            raise ValueError(f"consensus spec rejected: {val.message()}")
        member_index(spec, vehicle_id)

        def at(t: float, nb: Neighbors, own: np.ndarray) -> ConsensusAgentParams:
            return ConsensusAgentParams(spec=params, self_id=vehicle_id, own_higher=own)

        summary = f"beta={betas}, dt={spec.dt:g} s, {val.message()}"
        return Prepared(spec, self, spec.dt, at, summary)

    def compute(self, inp: LawInput, spec_params: ConsensusAgentParams | Mapping[str, Any]) -> GuidanceOutput:
        """Acceleration command of one follower (seed 001 control law)."""
        p = (
            spec_params
            if isinstance(spec_params, ConsensusAgentParams)
            else ConsensusAgentParams.from_mapping(spec_params)
        )
        spec = p.spec
        val = spec.validation
        if not val.ok:
            raise InvalidFormationSpec(val)
        assert spec.offsets is not None and p.own_higher is not None
        i = spec.agent_ids.index(p.self_id)
        row = spec.effective_adjacency()[i]
        beta = np.asarray(spec.beta)
        own = np.column_stack([inp.position[:2], inp.velocity[:2], p.own_higher])  # (2, 4)
        s_i = own @ beta - spec.beta[0] * spec.offsets[i]
        table = {nid: k for k, nid in enumerate(inp.neighbor_ids)}
        u = np.zeros(2)
        used: list[str] = []
        missing: list[str] = []
        zero_higher: list[str] = []
        for j in np.flatnonzero(row > 0.0):
            nid = spec.agent_ids[j]
            k = table.get(nid)
            if k is None:
                missing.append(nid)
                continue
            hj = p.neighbor_higher.get(nid)
            if hj is None:
                zero_higher.append(nid)
                hj = np.zeros((2, 2))
            xj = np.column_stack([inp.neighbor_positions[k, :2], inp.neighbor_velocities[k, :2], hj])
            s_j = xj @ beta - spec.beta[0] * spec.offsets[j]
            u -= row[j] * (s_i - s_j)
            used.append(nid)
        a_mat, b_vec = spec.chain_matrices()
        acc = own @ a_mat[2] + b_vec[2] * u
        jerk = own @ a_mat[3] + b_vec[3] * u
        return GuidanceOutput(
            mode="acceleration",
            law=self.name,
            acceleration=np.array([acc[0], acc[1], 0.0]),
            altitude=spec.altitude,
            diagnostics={
                "u_x": float(u[0]),
                "u_y": float(u[1]),
                "jerk_cmd_x": float(jerk[0]),
                "jerk_cmd_y": float(jerk[1]),
                "n_links": len(used),
                "missing_neighbors": ",".join(missing),
                "higher_derivatives_assumed_zero": ",".join(zero_higher),
                "max_spectral_radius": float(val.spectral_radii.max()),
                "leader_connected_option": spec.leader_connected_option,
            },
        )
