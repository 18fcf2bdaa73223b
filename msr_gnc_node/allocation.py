"""Thruster management in 6-DOF mode: body force and torque to the 8 open rates.

The chaser's 8 on/off thrusters give, per unit open rate, the body-frame wrench column
``A[:, i] = thrust · [d_i ; r_i × d_i]`` (force N over torque N m), so the wrenches the
thrusters can deliver over a control period form the zonotope ``Z = {A u : 0 ≤ u ≤ 1}``.

:class:`ThrusterAllocator` solves, lexicographically,

1. ``min ||A u - w||²`` over ``0 ≤ u ≤ 1`` (force and torque scaled to comparable units);
2. among the minimisers, ``min ½||u||² + λ Σ u`` (λ = ``fuel_weight``: the fuel-optimal
   firing, made unique by the small quadratic term).

For ``w`` inside ``Z`` (the normal case: the controller scales its demand into ``Z``,
see :meth:`ThrusterAllocator.feasible_scale`) step 1 is ``A u = w`` exactly, ``u`` lives on
the 2-dimensional null space of ``A`` and step 2 is the Euclidean projection of a point onto
a polygon, solved in closed form by enumerating its 129 candidate points. Outside ``Z`` a
small primal active-set method solves the (tiny-regularised) bounded least squares
problem. ``Z`` is described by its facets (normals orthogonal to 5 of the 8 columns),
which also gives the exact largest feasible scale of any wrench. No LP solver runs per step.

Channels can be left out (``available``, a recovery's closed valves): their columns of ``A`` are zero,
so no wrench asks for them. The exact stage is then not used (it needs every column: with one left out,
the null space of ``A`` holds that channel's unit vector and the candidates' rounding would not keep its
rate at 0); the bounded least squares keeps a left-out rate at exactly 0, since its column and row of
``AᵀA`` are zero and its multiplier is ``ρλ ≥ 0``. Seven of the reference eight columns do not positively
span R^6: ``Z`` then has facets through the origin (offset 0) and some directions cannot be delivered at all.

Both stages are compiled (:func:`allocate_wrench`, :func:`feasible_scale`); the GNC step
(:mod:`msr_gnc_node.gnc`) calls :func:`allocate_wrench` from its own compiled core with the
tables :class:`ThrusterAllocator` builds once (:attr:`ThrusterAllocator.kernel_settings`).
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from msr_common.compiled_math import clip
from msr_common.jit import njit
from msr_common.samples import BRANCH_A
from msr_common.scenario import Thrusters
from msr_common.thruster_layout import wrench_matrix

from .small_linalg import matvec, matvec_transposed

Array = NDArray[np.float64]

_FEAS_TOL = 1e-9
"""Tolerance on the normalised bounds and facets, dimensionless."""

ALLOCATED = 0
"""Status of :func:`allocate_wrench`: open rates found."""
WRENCH_NOT_FINITE = 1
"""Status of :func:`allocate_wrench`: the wrench holds inf or NaN."""
NOT_CONVERGED = 2
"""Status of :func:`allocate_wrench`: the bounded least squares did not converge."""


def raise_for_status(status: int, wrench: Array) -> None:
    """Raise the error an :func:`allocate_wrench` status other than :data:`ALLOCATED` stands for."""
    if status == WRENCH_NOT_FINITE:
        raise ValueError(f"wrench must be a finite (6,) [force N; torque N m], got {wrench!r}")
    if status == NOT_CONVERGED:
        raise RuntimeError(f"bounded least squares did not converge for wrench {wrench}")


# ---------------------------------------------------------------------------------- compiled cores
@njit
def _matvec(a: Array, x: Array) -> Array:
    """``a @ x`` (m,) of ``a`` (m, n) with numpy's floats: numpy takes a BLAS dot, not gemv, when m == 1."""
    if a.shape[0] == 1:
        return np.array([np.dot(a[0], x)])
    return a @ x


@njit
def feasible_scale(wrench_n: Array, facet_normals: Array, facet_offsets: Array) -> float:
    """Largest α ≥ 0 with ``α · wrench_n`` inside Z; ``inf`` if no facet bounds it.

    ``wrench_n`` (6,) normalised wrench, ``facet_normals`` (F, 6), ``facet_offsets`` (F,).
    """
    p = facet_normals @ wrench_n
    alpha = np.inf
    for i in range(p.shape[0]):
        if p[i] > 0:
            a = facet_offsets[i] / p[i]
            if a < alpha:
                alpha = a
    return alpha


@njit
def _exact(wn: Array, u0: Array, u_map_t: Array, cand0: Array, cand_map_t: Array) -> tuple[Array, bool]:
    """Minimum-fuel u (k,) with ``An u = wn``, 0 ≤ u ≤ 1; False if no candidate is feasible.

    The candidates' open rates ``u0 + u_map wn`` ((c k,)) and offsets from z0 ``cand0 + cand_map wn`` ((2 c,))
    are affine in the normalised wrench ``wn`` (6,) (:meth:`ThrusterAllocator._tabulate_candidates`); the maps
    come transposed, ``u_map_t`` (6, c k) and ``cand_map_t`` (6, 2 c), for :func:`matvec_transposed`.
    """
    n_cand = cand0.shape[0] // 2
    k = u0.shape[0] // n_cand
    u = u0 + matvec_transposed(u_map_t, wn)
    dz = cand0 + matvec_transposed(cand_map_t, wn)
    # The first candidate of the smallest distance among the feasible ones (numpy's argmin of the distances
    # with inf for the infeasible: candidate 0 when none is feasible). Tests without branches: which
    # candidates are feasible is data, and a branch on it mispredicts.
    best, d2_best, found = 0, np.inf, False
    for c in range(n_cand):
        ok = True
        for i in range(c * k, (c + 1) * k):  # NaN fails both tests, as it fails numpy's min and max
            ok &= (u[i] >= -_FEAS_TOL) & (u[i] <= 1.0 + _FEAS_TOL)
        d2 = dz[2 * c] * dz[2 * c] + dz[2 * c + 1] * dz[2 * c + 1]
        nearer = ok & (d2 < d2_best)
        best = c if nearer else best
        d2_best = d2 if nearer else d2_best
        found |= ok
    out = np.empty(k)
    for i in range(k):
        out[i] = clip(u[best * k + i], 0.0, 1.0)
    return out, found


@njit
def _split(fixed: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Indices (ascending) of the free and of the fixed variables of the working set ``fixed`` (k,)."""
    n_fixed = 0
    for i in range(fixed.shape[0]):
        n_fixed += fixed[i]
    free_idx = np.empty(fixed.shape[0] - n_fixed, dtype=np.int64)
    fixed_idx = np.empty(n_fixed, dtype=np.int64)
    n_free = n_fixed = 0
    for i in range(fixed.shape[0]):
        if fixed[i]:
            fixed_idx[n_fixed] = i
            n_fixed += 1
        else:
            free_idx[n_free] = i
            n_free += 1
    return free_idx, fixed_idx


@njit
def _bounded_least_squares(wn: Array, an: Array, h: Array, rho_lambda: float) -> tuple[Array, bool]:
    """Primal active-set solution (k,) of min ½||An u - wn||² + ρ(½||u||² + λΣu), 0 ≤ u ≤ 1; False if it
    did not converge.

    ``an`` (6, k) the normalised wrench matrix, ``h`` (k, k) = AnᵀAn + ρ I, ``rho_lambda`` = ρ λ.
    """
    k = an.shape[1]
    g = an.T @ wn - rho_lambda
    x = np.zeros(k)
    fixed = np.ones(k, dtype=np.bool_)  # working set: variables held at a bound
    tol = 1e-12
    for _ in range(10 * k + 10):
        free_idx, fixed_idx = _split(fixed)
        if free_idx.size > 0:
            h_ff = np.empty((free_idx.size, free_idx.size))
            rhs = np.empty(free_idx.size)
            for r, i in enumerate(free_idx):
                for c, j in enumerate(free_idx):
                    h_ff[r, c] = h[i, j]
                rhs[r] = g[i]
            if fixed_idx.size > 0:
                h_fx = np.empty((free_idx.size, fixed_idx.size))
                x_fx = np.empty(fixed_idx.size)
                for c, j in enumerate(fixed_idx):
                    x_fx[c] = x[j]
                    for r, i in enumerate(free_idx):
                        h_fx[r, c] = h[i, j]
                rhs = rhs - _matvec(h_fx, x_fx)
            p_free = np.linalg.solve(h_ff, rhs)
            inside = True
            for r in range(free_idx.size):
                inside = inside and -tol <= p_free[r] <= 1.0 + tol
            if inside:  # the fixed variables stay at their bounds
                for r, i in enumerate(free_idx):
                    x[i] = clip(p_free[r], 0.0, 1.0)
            else:
                # step towards p until the first bound is hit
                dx = np.zeros(k)
                for r, i in enumerate(free_idx):
                    dx[i] = p_free[r] - x[i]
                a_lo = np.full(k, np.inf)
                a_hi = np.full(k, np.inf)
                for i in free_idx:
                    if dx[i] < 0:
                        a_lo[i] = -x[i] / dx[i]
                    elif dx[i] > 0:
                        a_hi[i] = (1.0 - x[i]) / dx[i]
                i_hit, a_hit = 0, np.inf  # first index of the smallest step (numpy's argmin)
                for i in range(k):
                    a = a_lo[i] if a_lo[i] <= a_hi[i] else a_hi[i]
                    if a < a_hit:
                        i_hit, a_hit = i, a
                step = 1.0 if 1.0 < a_hit else a_hit
                for i in range(k):
                    x[i] = clip(x[i] + step * dx[i], 0.0, 1.0)
                x[i_hit] = 0.0 if a_lo[i_hit] <= a_hi[i_hit] else 1.0
                fixed[i_hit] = True
                continue
        grad = h @ x - g
        i_min, m_min = 0, np.inf  # the fixed variable whose multiplier (≥ 0 at the optimum) is the most negative
        for i in range(k):
            if fixed[i]:
                m = grad[i] if x[i] <= 0.5 else -grad[i]
                if m < m_min:
                    i_min, m_min = i, m
        if m_min >= -1e-14:
            return x, True
        fixed[i_min] = False
    return x, False


@njit
def allocate_wrench(
    wrench: Array,
    scale: Array,
    facet_normals_t: Array,
    facet_offsets: Array,
    exact: bool,
    u0: Array,
    u_map_t: Array,
    cand0: Array,
    cand_map_t: Array,
    an: Array,
    h: Array,
    rho_lambda: float,
) -> tuple[Array, int]:
    """Open rates (k,) in [0, 1] for the body wrench (6,) [force N; torque N m], and a status
    (:data:`ALLOCATED`, :data:`WRENCH_NOT_FINITE`, :data:`NOT_CONVERGED`).

    Settings: the normalisation ``scale`` (6,), the facets of Z (:func:`feasible_scale`; the normals
    transposed, ``facet_normals_t`` (6, F)), whether the exact stage applies (``exact``: rank 6 and a
    2-dimensional null space) with its tables (:func:`_exact`), and the least-squares terms
    (:func:`_bounded_least_squares`).
    """
    k = an.shape[1]
    for i in range(6):
        if not np.isfinite(wrench[i]):
            return np.zeros(k), WRENCH_NOT_FINITE
    wn = wrench / scale
    if exact and _inside(wn, facet_normals_t, facet_offsets):
        u, found = _exact(wn, u0, u_map_t, cand0, cand_map_t)
        if found:
            return u, ALLOCATED
    u, converged = _bounded_least_squares(wn, an, h, rho_lambda)
    return u, ALLOCATED if converged else NOT_CONVERGED


@njit
def _inside(wn: Array, facet_normals_t: Array, facet_offsets: Array) -> bool:
    """Whether the normalised wrench ``wn`` (6,) is inside Z (every facet's ``n · wn - h ≤`` the tolerance).

    ``facet_normals_t`` (6, F) the facet normals transposed, ``facet_offsets`` (F,).
    """
    p = matvec_transposed(facet_normals_t, wn)
    for f in range(p.shape[0]):
        if not p[f] - facet_offsets[f] <= _FEAS_TOL:
            return False
    return True


class ThrusterAllocator:
    """Body wrench to open rates in [0, 1] (bounded least squares, then minimum fuel).

    Parameters
    ----------
    thrust_n, positions_body_m, directions_body : thruster layout, see :func:`msr_common.thruster_layout.wrench_matrix`.
    fuel_weight : λ of the second stage, per unit open rate. λ ≫ 0.01 (the usual rates)
        makes the firing fuel-optimal (min Σu); λ = 0 gives the minimum-norm firing.
    torque_arm_m : length dividing torques to compare them with forces in the least-squares
        norm; default the mean distance of the thrusters from the centre of mass.
    available : (k,) the channels the allocator may fire (default all); the others get open rate 0.
    """

    def __init__(
        self,
        thrust_n: float,
        positions_body_m: Sequence[Sequence[float]],
        directions_body: Sequence[Sequence[float]],
        fuel_weight: float = 1.0,
        torque_arm_m: float | None = None,
        available: Sequence[bool] | None = None,
    ) -> None:
        if fuel_weight < 0:
            raise ValueError(f"fuel_weight={fuel_weight} must be non-negative")
        matrix = wrench_matrix(thrust_n, positions_body_m, directions_body)
        k = matrix.shape[1]
        mask = np.ones(k, dtype=bool) if available is None else np.array(available, dtype=bool)
        if mask.shape != (k,):
            raise ValueError(f"available must be ({k},) flags, one per thruster, got {available!r}")
        mask.setflags(write=False)
        self.available = mask
        """(k,) the channels the allocator may fire."""
        self.matrix = matrix if mask.all() else matrix * mask
        """(6, k) body wrench per unit open rate: force N, torque N m (zero columns for the channels left out)."""
        self.n_thrusters = k
        self.fuel_weight = float(fuel_weight)
        arm = float(np.mean(np.linalg.norm(np.asarray(positions_body_m, float), axis=1)))
        arm = torque_arm_m if torque_arm_m is not None else (arm if arm > 0 else 1.0)
        if arm <= 0:
            raise ValueError(f"torque_arm_m={torque_arm_m} must be positive")
        self.scale = np.array([thrust_n] * 3 + [thrust_n * arm] * 3, dtype=float)
        """(6,) division that makes wrenches dimensionless (thrust and thrust × arm)."""
        an = self.matrix / self.scale[:, None]
        self._rank = int(np.linalg.matrix_rank(an))
        self._ones = np.ones(k)
        # Bounded least squares (infeasible wrenches): H = AᵀA + ρ I, tiny ρ for uniqueness.
        self._rho = 1e-9
        self._h = an.T @ an + self._rho * np.eye(k)
        self._facets_n, self._facets_h = self._facets(an) if self._rank == 6 else (np.zeros((0, 6)), np.zeros(0))
        self._null_dim = 0
        if self._rank == 6 and mask.all():
            self._setup_null_space(an)
        exact = self._null_dim == 2
        # ``an`` keeps the memory order numpy gave it (Fortran): BLAS then runs the same kernel for
        # ``an.T @ wn`` as the numpy code did, so the compiled least squares gives the same floats.
        self.kernel_settings = (
            self.scale,
            np.ascontiguousarray(self._facets_n.T),
            self._facets_h,
            exact,
            self._u0 if exact else np.zeros(0),
            np.ascontiguousarray(self._u_map.T) if exact else np.zeros((6, 0)),
            self._cand0 if exact else np.zeros(0),
            np.ascontiguousarray(self._cand_map.T) if exact else np.zeros((6, 0)),
            an,
            self._h,
            self._rho * self.fuel_weight,
        )
        """The settings of :func:`allocate_wrench` after the wrench, in order."""

    @classmethod
    def of(
        cls,
        thrusters: Thrusters,
        fuel_weight: float = 1.0,
        branch: int = BRANCH_A,
        available: Sequence[bool] | None = None,
    ) -> ThrusterAllocator:
        """Allocator for a scenario's ``thrusters`` section: the layout of ``branch`` (:data:`BRANCH_A` or
        :data:`BRANCH_B`, :meth:`Thrusters.branch_layout`) over its ``available`` (8,) channels (default all).

        One object per layout, fuel weight and channels in a process: it holds no state (its arrays are only
        read), and every run of a campaign would otherwise build the same tables again (6 ms of SVDs and
        inverses). Branch B with branch A's layout and every channel is branch A's allocator.
        """
        t = thrusters
        positions_m, directions = t.branch_layout(branch)
        mask = None
        if available is not None:
            flags = tuple(bool(a) for a in available)
            if len(flags) != len(positions_m):
                raise ValueError(f"available must be ({len(positions_m)},) flags, one per channel, got {available!r}")
            mask = None if all(flags) else flags
        return _allocator_of(
            float(t.thrust_n),
            tuple(tuple(p) for p in positions_m),
            tuple(tuple(d) for d in directions),
            float(fuel_weight),
            mask,
        )

    # ------------------------------------------------------------------ attainable set
    @staticmethod
    def _facets(an: Array) -> tuple[Array, Array]:
        """Facet normals (F, 6) and offsets (F,) of the normalised zonotope ``{An u}``."""
        normals = []
        for subset in itertools.combinations(range(an.shape[1]), 5):
            cols = an[:, subset]
            _, s, vt = np.linalg.svd(cols.T)
            if s[-1] < 1e-9 * s[0]:
                continue  # these 5 columns do not span a hyperplane
            nrm = vt[-1]
            normals.append(nrm)
            normals.append(-nrm)
        nn = np.array(normals)
        hh = np.maximum(nn @ an, 0.0).sum(axis=1)
        return nn, hh

    @property
    def facet_normals(self) -> Array:
        """(F, 6) outward unit normals of the facets of Z, in normalised wrench units (w / scale)."""
        return self._facets_n

    @property
    def facet_offsets(self) -> Array:
        """(F,) support values h: a normalised wrench w is deliverable iff normals @ w <= h."""
        return self._facets_h

    @property
    def bounding_facets(self) -> NDArray[np.bool_]:
        """(F,) the facets of Z off the origin (offset above the tolerance): those that bound a scaled wrench.
        All of them when the columns positively span R^6; a facet through the origin bounds no scale."""
        return self._facets_h > _FEAS_TOL

    @property
    def full_rank(self) -> bool:
        """Whether the thrusters span all 6 force/torque directions."""
        return self._rank == 6

    def wrench(self, open_rates: Array) -> Array:
        """Body wrench (6,) [force N; torque N m] of open rates (k,) (the GNC step's own product)."""
        return matvec(self.matrix, np.ascontiguousarray(open_rates, dtype=float))

    def feasible_scale(self, wrench: Array) -> float:
        """Largest α ≥ 0 with ``α · wrench`` deliverable (inside Z); ``inf`` for a zero wrench.

        Exact (from the facets of Z). Returns 0 when the thrusters do not span 6 dimensions.
        """
        if not self.full_rank:
            return 0.0
        return float(feasible_scale(np.asarray(wrench, float) / self.scale, self._facets_n, self._facets_h))

    # ------------------------------------------------------------------ exact (feasible) path
    def _setup_null_space(self, an: Array) -> None:
        k = an.shape[1]
        vt = np.linalg.svd(an)[2]
        self._pinv = np.linalg.pinv(an)
        null = vt[6:].T  # (k, k-6) orthonormal
        self._null = null
        self._null_dim = null.shape[1]
        if self._null_dim != 2:
            return
        rows = null  # row i: how u_i moves with z
        norms2 = np.sum(rows * rows, axis=1)
        self._row_ok = norms2 > 1e-18
        self._rows = rows
        self._norms2 = np.where(self._row_ok, norms2, 1.0)
        pi, pj, inv = [], [], []
        for i, j in itertools.combinations(range(k), 2):
            m = np.array([rows[i], rows[j]])
            det = np.linalg.det(m)
            if abs(det) < 1e-12:
                continue
            pi.append(i)
            pj.append(j)
            inv.append(np.linalg.inv(m))
        self._pi = np.array(pi, dtype=int)
        self._pj = np.array(pj, dtype=int)
        inv_a = np.array(inv)
        self._i00, self._i01 = inv_a[:, 0, 0], inv_a[:, 0, 1]
        self._i10, self._i11 = inv_a[:, 1, 0], inv_a[:, 1, 1]
        self._z0 = -self.fuel_weight * (null.T @ self._ones)
        self._tabulate_candidates()

    def _candidates(self, up: Array) -> tuple[Array, Array]:
        """Candidate points z (c, 2) of the polygon projection and their open rates u (c, k).

        The candidates are z0 itself, its projections on the 2k constraint lines and the
        intersections of the lines of every two thrusters (4 bound combinations each).
        Both outputs are affine in ``up``; :meth:`_setup_null_space` tabulates that map.
        """
        z0 = self._z0
        b = np.stack([-up, 1.0 - up])  # (2, k): lower and upper bounds on rows @ z
        rows = self._rows
        gap = (b - rows @ z0) / self._norms2  # (2, k)
        zl = z0 + gap.reshape(-1, 1) * np.vstack([rows, rows])  # (2k, 2)
        bi = b[[0, 0, 1, 1]][:, self._pi]
        bj = b[[0, 1, 0, 1]][:, self._pj]
        zvx = (self._i00 * bi + self._i01 * bj).ravel()
        zvy = (self._i10 * bi + self._i11 * bj).ravel()
        cand = np.vstack([z0[None, :], zl, np.column_stack([zvx, zvy])])
        return cand, up + cand @ rows.T

    def _tabulate_candidates(self) -> None:
        """Affine maps from the normalised wrench to the candidates' u and distance terms."""
        k = self.n_thrusters
        c0, u0 = self._candidates(np.zeros(k))
        jc, ju = [], []
        for i in range(k):
            e = np.zeros(k)
            e[i] = 1.0
            c1, u1 = self._candidates(e)
            jc.append((c1 - c0).ravel())
            ju.append((u1 - u0).ravel())
        jc_a = np.array(jc).T @ self._pinv  # (2c, 6)
        ju_a = np.array(ju).T @ self._pinv  # (c k, 6)
        self._cand0 = (c0 - self._z0).ravel()  # candidate minus z0 at wn = 0
        self._cand_map = jc_a
        self._u0 = u0.ravel()
        self._u_map = ju_a

    # ------------------------------------------------------------------ public entry points
    def allocate_wrench(self, wrench: Array) -> Array:
        """Open rates (k,) in [0, 1] for the body wrench (6,) [force N; torque N m]."""
        w = np.asarray(wrench, dtype=float)
        if w.shape != (6,):
            raise ValueError(f"wrench must be a finite (6,) [force N; torque N m], got {w!r}")
        u, status = allocate_wrench(w, *self.kernel_settings)
        if status != ALLOCATED:
            raise_for_status(status, w)
        return u

    def allocate(self, force_body_n: Array, torque_body_nm: Array) -> Array:
        """Open rates (k,) in [0, 1] for a body force (3,) N and torque (3,) N m."""
        return self.allocate_wrench(np.concatenate([force_body_n, torque_body_nm]))


@functools.lru_cache(maxsize=16)
def _allocator_of(
    thrust_n: float,
    positions_body_m: tuple[tuple[float, ...], ...],
    directions_body: tuple[tuple[float, ...], ...],
    fuel_weight: float,
    available: tuple[bool, ...] | None,
) -> ThrusterAllocator:
    """The allocator of one layout over some channels (None: all; :meth:`ThrusterAllocator.of`)."""
    return ThrusterAllocator(thrust_n, positions_body_m, directions_body, fuel_weight=fuel_weight, available=available)
