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
a polygon, solved in closed form by enumerating its 129 candidate points (vectorised,
~25 µs). Outside ``Z`` a small primal active-set method solves the (tiny-regularised)
bounded least squares problem. ``Z`` is described by its facets (normals orthogonal to
5 of the 8 columns), which also gives the exact largest feasible scale of any wrench.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from msr_common.scenario import Thrusters
from msr_common.thruster_layout import wrench_matrix

Array = NDArray[np.float64]

_FEAS_TOL = 1e-9
"""Tolerance on the normalised bounds and facets, dimensionless."""


class ThrusterAllocator:
    """Body wrench to open rates in [0, 1] (bounded least squares, then minimum fuel).

    Parameters
    ----------
    thrust_n, positions_body_m, directions_body : thruster layout, see :func:`msr_common.thruster_layout.wrench_matrix`.
    fuel_weight : λ of the second stage, per unit open rate. λ ≫ 0.01 (the usual rates)
        makes the firing fuel-optimal (min Σu); λ = 0 gives the minimum-norm firing.
    torque_arm_m : length dividing torques to compare them with forces in the least-squares
        norm; default the mean distance of the thrusters from the centre of mass.
    """

    def __init__(
        self,
        thrust_n: float,
        positions_body_m: Sequence[Sequence[float]],
        directions_body: Sequence[Sequence[float]],
        fuel_weight: float = 1.0,
        torque_arm_m: float | None = None,
    ) -> None:
        if fuel_weight < 0:
            raise ValueError(f"fuel_weight={fuel_weight} must be non-negative")
        self.matrix = wrench_matrix(thrust_n, positions_body_m, directions_body)
        """(6, k) body wrench per unit open rate: force N, torque N m."""
        k = self.matrix.shape[1]
        self.n_thrusters = k
        self.fuel_weight = float(fuel_weight)
        arm = float(np.mean(np.linalg.norm(np.asarray(positions_body_m, float), axis=1)))
        arm = torque_arm_m if torque_arm_m is not None else (arm if arm > 0 else 1.0)
        if arm <= 0:
            raise ValueError(f"torque_arm_m={torque_arm_m} must be positive")
        self.scale = np.array([thrust_n] * 3 + [thrust_n * arm] * 3, dtype=float)
        """(6,) division that makes wrenches dimensionless (thrust and thrust × arm)."""
        an = self.matrix / self.scale[:, None]
        self._an = an
        self._rank = int(np.linalg.matrix_rank(an))
        self._ones = np.ones(k)
        # Bounded least squares (infeasible wrenches): H = AᵀA + ρ I, tiny ρ for uniqueness.
        self._rho = 1e-9
        self._h = an.T @ an + self._rho * np.eye(k)
        self._facets_n, self._facets_h = self._facets(an) if self._rank == 6 else (np.zeros((0, 6)), np.zeros(0))
        if self._rank == 6:
            self._setup_null_space(an)

    @classmethod
    def of(cls, thrusters: Thrusters, fuel_weight: float = 1.0) -> ThrusterAllocator:
        """Allocator for a scenario's ``thrusters`` section."""
        t = thrusters
        return cls(t.thrust_n, t.positions_body_m, t.directions_body, fuel_weight=fuel_weight)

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
    def full_rank(self) -> bool:
        """Whether the thrusters span all 6 force/torque directions."""
        return self._rank == 6

    def wrench(self, open_rates: Array) -> Array:
        """Body wrench (6,) [force N; torque N m] of open rates (k,)."""
        return self.matrix @ open_rates

    def feasible_scale(self, wrench: Array) -> float:
        """Largest α ≥ 0 with ``α · wrench`` deliverable (inside Z); ``inf`` for a zero wrench.

        Exact (from the facets of Z). Returns 0 when the thrusters do not span 6 dimensions.
        """
        if not self.full_rank:
            return 0.0
        p = self._facets_n @ (np.asarray(wrench, float) / self.scale)
        pos = p > 0
        if not pos.any():
            return float("inf")
        return float(np.min(self._facets_h[pos] / p[pos]))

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
        self._n_cand = c0.shape[0]
        self._cand0 = (c0 - self._z0).ravel()  # candidate minus z0 at wn = 0
        self._cand_map = jc_a
        self._u0 = u0.ravel()
        self._u_map = ju_a

    def _exact(self, wn: Array) -> Array | None:
        """Minimum-fuel u with ``An u = wn``, 0 ≤ u ≤ 1; None if no candidate is feasible."""
        k = self.n_thrusters
        u = (self._u0 + self._u_map @ wn).reshape(self._n_cand, k)
        ok = (u.min(axis=1) >= -_FEAS_TOL) & (u.max(axis=1) <= 1.0 + _FEAS_TOL)
        if not ok.any():
            return None
        dz = (self._cand0 + self._cand_map @ wn).reshape(self._n_cand, 2)
        d2 = np.where(ok, dz[:, 0] ** 2 + dz[:, 1] ** 2, np.inf)
        return np.clip(u[int(np.argmin(d2))], 0.0, 1.0)

    # ------------------------------------------------------------------ bounded least squares
    def _bounded_least_squares(self, wn: Array) -> Array:
        """Primal active-set solution of min ½||An u - wn||² + ρ(½||u||² + λΣu), 0 ≤ u ≤ 1."""
        k = self.n_thrusters
        h = self._h
        g = self._an.T @ wn - self._rho * self.fuel_weight * self._ones
        x = np.zeros(k)
        fixed = np.ones(k, dtype=bool)  # working set: variables held at a bound
        tol = 1e-12
        for _ in range(10 * k + 10):
            free = ~fixed
            if free.any():
                p = x.copy()
                rhs = g[free] - h[np.ix_(free, fixed)] @ x[fixed]
                p[free] = np.linalg.solve(h[np.ix_(free, free)], rhs)
                if np.all(p[free] >= -tol) and np.all(p[free] <= 1.0 + tol):
                    x = np.clip(p, 0.0, 1.0)
                else:
                    # step towards p until the first bound is hit
                    dx = p - x
                    with np.errstate(divide="ignore", invalid="ignore"):
                        a_lo = np.where(free & (dx < 0), -x / dx, np.inf)
                        a_hi = np.where(free & (dx > 0), (1.0 - x) / dx, np.inf)
                    a_all = np.minimum(a_lo, a_hi)
                    i = int(np.argmin(a_all))
                    x = np.clip(x + min(a_all[i], 1.0) * dx, 0.0, 1.0)
                    x[i] = 0.0 if a_lo[i] <= a_hi[i] else 1.0
                    fixed[i] = True
                    continue
            grad = h @ x - g
            mult = np.where(x <= 0.5, grad, -grad)  # must be ≥ 0 for the fixed variables
            mult = np.where(fixed, mult, np.inf)
            i = int(np.argmin(mult))
            if mult[i] >= -1e-14:
                return x
            fixed[i] = False
        raise RuntimeError(f"bounded least squares did not converge for normalised wrench {wn}")

    # ------------------------------------------------------------------ public entry points
    def allocate_wrench(self, wrench: Array) -> Array:
        """Open rates (k,) in [0, 1] for the body wrench (6,) [force N; torque N m]."""
        w = np.asarray(wrench, dtype=float)
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise ValueError(f"wrench must be a finite (6,) [force N; torque N m], got {w!r}")
        wn = w / self.scale
        if self.full_rank and self._null_dim == 2 and np.max(self._facets_n @ wn - self._facets_h) <= _FEAS_TOL:
            u = self._exact(wn)
            if u is not None:
                return u
        return self._bounded_least_squares(wn)

    def allocate(self, force_body_n: Array, torque_body_nm: Array) -> Array:
        """Open rates (k,) in [0, 1] for a body force (3,) N and torque (3,) N m."""
        return self.allocate_wrench(np.concatenate([force_body_n, torque_body_nm]))
