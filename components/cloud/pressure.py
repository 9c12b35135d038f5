"""The pressure Poisson problem of the projection (paper eq 28, steps 5–6) and its four solvers.

We solve A φ = -∇·u* with A = -∇² (7-point, cell centred) and φ = (dt/ρ) p, so that u = u* - ∇φ is
divergence free (step 6). Solid cells are excluded (Neumann: no flux through solid faces); outside the
box φ = 0 (the open boundary, Dirichlet), which makes A symmetric positive definite: CG applies and
there is no null space to remove. Arrays are padded by one ghost layer (see ``kernels``).

Solvers (all stop at ‖b - Aφ‖₂ ≤ tol ‖b‖₂ or at the iteration cap, and report the true residual):
``jacobi`` (Jacobi sweeps), ``sor`` (red-black Gauss–Seidel, over-relaxed), ``cg`` (conjugate
gradients) and ``mgpcg`` (CG preconditioned by one symmetric geometric-multigrid V-cycle, in
float32, with semi-coarsening of anisotropic grids, coarse boundaries that stay closed where the
fine grid's are, and extra Gauss–Seidel sweeps on the fluid cells next to solids).

Boundary sweeps: a coarse cell is fluid where any of its children is, so next to the terrain the
coarse grids see more fluid than the fine one and their correction is poorest there; McAdams, Sifakis
and Teran (2010, "A parallel multigrid Poisson solver for fluids simulation on large grids") restore
the convergence by smoothing that band more. Measured on a pressure problem of the paper-scale scene
(80³, terrain, warm start): 7 mgpcg iterations without, 5 with two sweeps on the band of one cell
(2 % of the cells), the solve about a fifth faster; a box without solids is unchanged (empty band).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from kegon.framework.numerics import cg_step, jacobi_sweep

from . import pressure_kernels as K

CHECK_EVERY = 10  # sweeps between residual checks of the stationary solvers (jacobi, sor)
# The multigrid preconditioner runs in float32: it only has to be a fixed symmetric positive operator
# (CG in float64 reaches the tolerance either way), and with the couplings passed as float32 too the
# smoother and residual vectorise twice as wide (the project phase of ``kegon bench cloud``).
MG_DTYPE = np.float32


@dataclasses.dataclass
class Level:
    """One grid of the multigrid hierarchy (level 0 is the simulation grid). Arrays padded.

    The solvers work on level 0 (``diag``, ``inv_diag``); the multigrid preconditioner on every level
    with its own copies in ``MG_DTYPE`` (``mc``, ``mdiag``, ``minv``, ``x``, ``b``, ``r``).
    """

    diag: np.ndarray  # diagonal of A, 0 on solid cells
    inv_diag: np.ndarray  # 1/diag, 0 on solid cells
    c: tuple[float, float, float]  # off-diagonal couplings 1/h² per axis
    factors: tuple[int, int, int]  # coarsening factor per axis to the next level (1 or 2)
    mc: tuple  # c as MG_DTYPE scalars (a float64 scalar would widen the kernels)
    mdiag: np.ndarray
    minv: np.ndarray
    x: np.ndarray
    b: np.ndarray
    r: np.ndarray
    band: np.ndarray  # flat padded indices of the fluid cells next to a solid cell (the boundary sweeps)

    @property
    def work(self) -> int:
        """Cells of the level: the work that decides whether a kernel runs on threads."""
        return self.diag.size


@dataclasses.dataclass(frozen=True)
class SolveResult:
    iterations: int
    residual: float  # relative: ‖b - Aφ‖₂ / ‖b‖₂ (0 when b = 0)
    converged: bool


def _diagonal(fluid: np.ndarray, c, ghost_open: np.ndarray | None = None) -> np.ndarray:
    """Diagonal of A on the padded grid: Σ over non-solid neighbours (open boundary counts) of 1/h².

    ``ghost_open`` (padded, float): how open each ghost cell of the box boundary is (1 on the
    simulation grid; on coarse grids the fraction of the fine boundary faces beneath it that are
    open, see :func:`_coarse_ghosts`). None: all open.
    """
    nx, ny, nz = fluid.shape
    o = np.ones((nx + 2, ny + 2, nz + 2)) if ghost_open is None else ghost_open.copy()
    o[1:-1, 1:-1, 1:-1] = fluid
    d = np.zeros((nx + 2, ny + 2, nz + 2))
    core = d[1:-1, 1:-1, 1:-1]
    core += c[0] * (o[:-2, 1:-1, 1:-1] + o[2:, 1:-1, 1:-1])
    core += c[1] * (o[1:-1, :-2, 1:-1] + o[1:-1, 2:, 1:-1])
    core += c[2] * (o[1:-1, 1:-1, :-2] + o[1:-1, 1:-1, 2:])
    core *= fluid
    return d


def _block_mean(a: np.ndarray, f1: int, f2: int) -> np.ndarray:
    """Mean over blocks of f1 x f2 entries of a 2-d array (a short last block averages what it has)."""
    n1, n2 = a.shape
    p1, p2 = n1 + (n1 % f1), n2 + (n2 % f2)
    total = np.zeros((p1, p2))
    count = np.zeros((p1, p2))
    total[:n1, :n2] = a
    count[:n1, :n2] = 1.0
    shape = (p1 // f1, f1, p2 // f2, f2)
    return total.reshape(shape).sum(axis=(1, 3)) / count.reshape(shape).sum(axis=(1, 3))


def _coarse_ghosts(ghost_open: np.ndarray, fluid: np.ndarray, factors, coarse_shape) -> np.ndarray:
    """The coarse grid's ghost openness: per coarse boundary face, the fraction of the fine boundary
    faces beneath it that are open (fine ghost open and the fine boundary cell fluid).

    Without it a coarse cell that merges fluid with a solid floor or wall lying on the box boundary
    would see the open (Dirichlet) boundary where the fine grid has a closed (Neumann) one, and the
    coarse correction would be wrong for the smoothest errors: mgpcg would need more iterations
    (``kegon bench cloud --all-solvers`` reports them)."""
    o = np.asarray(ghost_open, float).copy()
    o[1:-1, 1:-1, 1:-1] = fluid
    fx, fy, fz = factors
    out = np.zeros(tuple(n + 2 for n in coarse_shape))
    out[0, 1:-1, 1:-1] = _block_mean(o[0, 1:-1, 1:-1] * o[1, 1:-1, 1:-1], fy, fz)
    out[-1, 1:-1, 1:-1] = _block_mean(o[-1, 1:-1, 1:-1] * o[-2, 1:-1, 1:-1], fy, fz)
    out[1:-1, 0, 1:-1] = _block_mean(o[1:-1, 0, 1:-1] * o[1:-1, 1, 1:-1], fx, fz)
    out[1:-1, -1, 1:-1] = _block_mean(o[1:-1, -1, 1:-1] * o[1:-1, -2, 1:-1], fx, fz)
    out[1:-1, 1:-1, 0] = _block_mean(o[1:-1, 1:-1, 0] * o[1:-1, 1:-1, 1], fx, fy)
    out[1:-1, 1:-1, -1] = _block_mean(o[1:-1, 1:-1, -1] * o[1:-1, 1:-1, -2], fx, fy)
    return out


def _coarsen(fluid: np.ndarray, factors) -> np.ndarray:
    """A coarse cell (``factors`` fine cells per axis, 1 or 2) is fluid when any of its children is."""
    shape = [n + (n % 2 if f == 2 else 0) for n, f in zip(fluid.shape, factors)]
    padded = np.zeros(shape, bool)
    padded[: fluid.shape[0], : fluid.shape[1], : fluid.shape[2]] = fluid
    cx, cy, cz = (s // f for s, f in zip(shape, factors))
    fx, fy, fz = factors
    return padded.reshape(cx, fx, cy, fy, cz, fz).any(axis=(1, 3, 5))


def coarsening_factors(shape, spacing) -> tuple[int, int, int]:
    """Per axis 2 (coarsen) or 1 (keep): semi-coarsening of an anisotropic grid.

    An axis is coarsened when its spacing is within √2 of the finest one (and it has cells to
    spare), so that the coarse grids approach equal spacings: a point smoother damps the error only
    along the strongly coupled (finely spaced) axes, and coarsening those alone keeps the coarse
    correction effective: fewer mgpcg iterations on anisotropic grids such as the bench scene's
    (``kegon bench cloud --all-solvers``).
    """
    finest = min(spacing)
    return tuple(2 if (h <= math.sqrt(2.0) * finest and n > 1) else 1 for n, h in zip(shape, spacing))


def boundary_band(fluid: np.ndarray) -> np.ndarray:
    """Flat int64 indices into the padded arrays of the fluid cells with a solid cell among their 26
    neighbours, ascending (the box's ghost layer is open, not solid)."""
    solid = np.pad(~fluid, 1)
    near = np.zeros(fluid.shape, bool)
    nx, ny, nz = fluid.shape
    for a in range(3):
        for b in range(3):
            for c in range(3):
                near |= solid[a : a + nx, b : b + ny, c : c + nz]
    i, j, k = np.nonzero(near & fluid)
    return ((i + 1) * (ny + 2) + j + 1) * (nz + 2) + k + 1


class PoissonProblem:
    """A = -∇² on the fluid cells of one grid, with the multigrid hierarchy built once at setup."""

    def __init__(
        self,
        fluid: np.ndarray,
        spacing,
        *,
        coarsest: int = 4,
        smoothing: int = 2,
        coarse_sweeps: int = 20,
        boundary_sweeps: int = 2,
        omega: float | None = None,
    ):
        self.shape = fluid.shape
        self.smoothing = smoothing
        self.coarse_sweeps = coarse_sweeps
        self.boundary_sweeps = boundary_sweeps
        n = max(fluid.shape)
        # the optimal SOR factor of the model Dirichlet problem on the longest axis
        self.omega = omega if omega is not None else 2.0 / (1.0 + math.sin(math.pi / (n + 1)))
        self.levels: list[Level] = []
        h = np.asarray(spacing, float)
        mask = np.asarray(fluid, bool)
        ghosts = np.ones(tuple(n + 2 for n in mask.shape))  # the simulation grid: all open
        while True:
            c = tuple(float(v) for v in 1.0 / h**2)
            diag = _diagonal(mask, c, ghosts)
            inv = np.zeros_like(diag)
            np.divide(1.0, diag, out=inv, where=diag > 0)
            z = np.zeros(diag.shape, MG_DTYPE)
            factors = coarsening_factors(mask.shape, h)
            self.levels.append(
                Level(
                    diag,
                    inv,
                    c,
                    factors,
                    tuple(MG_DTYPE(v) for v in c),
                    diag.astype(MG_DTYPE),
                    inv.astype(MG_DTYPE),
                    z,
                    z.copy(),
                    z.copy(),
                    boundary_band(mask),
                )
            )
            if min(mask.shape) <= coarsest or min(mask.shape) < 2:
                break
            coarse = _coarsen(mask, factors)
            ghosts = _coarse_ghosts(ghosts, mask, factors, coarse.shape)
            mask = coarse
            h = h * np.asarray(factors, float)
        top = self.levels[0]
        self.work = {name: np.zeros_like(top.diag) for name in ("r", "p", "q", "tmp")}

    # -- operators ---------------------------------------------------------------------------------
    def residual(self, x, b, r) -> float:
        """r = b - A x on level 0; returns ‖r‖₂."""
        lv = self.levels[0]
        return math.sqrt(K.poisson_residual(lv.work, x, b, lv.diag, *lv.c, r))

    def _rb(self, lv: Level, x, b, color: int, omega: float = 1.0) -> None:
        """A red-black half sweep of the solver (float64, level 0)."""
        K.redblack_sweep(lv.work, x, b, lv.inv_diag, *lv.c, color, omega)

    def _mg_rb(self, lv: Level, color: int) -> None:
        """A Gauss-Seidel half sweep of the multigrid smoother on the level's own arrays."""
        K.redblack_sweep(lv.work, lv.x, lv.b, lv.minv, *lv.mc, color, MG_DTYPE(1.0))

    def _mg_pair(self, lv: Level, first: int) -> None:
        """Half sweeps of colour ``first`` then of the other, fused (:func:`~.pressure_kernels.redblack_pair`)."""
        args = (lv.x, lv.b, lv.minv, *lv.mc)
        cuts = K.redblack_pair.cuts(lv.work, *args, first, MG_DTYPE(1.0))
        K.redblack_pair.run(cuts, *args, first, MG_DTYPE(1.0))
        K.sweep_planes(*args, 1 - first, MG_DTYPE(1.0), K.pair_edges(tuple(cuts)))

    def _boundary_sweeps(self, lv: Level, backward: bool) -> None:
        """Gauss–Seidel on the level's band next to solids (module docstring): forward after the
        pre-smoothing, backward before the post-smoothing (its adjoint: the V-cycle stays symmetric)."""
        if self.boundary_sweeps and len(lv.band):
            K.band_gauss_seidel(lv.x, lv.b, lv.minv, *lv.mc, lv.band, self.boundary_sweeps, backward)

    def precondition(self, r: np.ndarray) -> tuple[np.ndarray, float]:
        """z = M r, one V-cycle on the residual: returns z (``levels[0].x``, MG_DTYPE; CG reads it
        as it is, no float64 copy) and r·z."""
        z = self.levels[0].x
        self.vcycle(0, r)
        return z, K.dot(r.size, r.ravel(), z.ravel())

    def vcycle(self, level: int, source: np.ndarray) -> None:
        """levels[level].x ≈ A⁻¹ source by one V-cycle from x = 0; symmetric (red–black pre,
        black–red post smoothing, restriction = Pᵀ / (cells per coarse cell)), so that it is a valid
        preconditioner for CG. ``source`` is the level's ``b`` below level 0 (the restriction's
        output); at level 0 the first half sweep reads it and fills ``b``."""
        lv = self.levels[level]
        if level == len(self.levels) - 1:
            lv.x[...] = 0.0
            if source is not lv.b:
                lv.b[...] = source
            K.symmetric_gauss_seidel(lv.x, lv.b, lv.minv, *lv.mc, self.coarse_sweeps)
            return
        K.first_half_sweep(lv.work, source, lv.b, lv.x, lv.minv, 0)
        self._mg_rb(lv, 1)
        for _ in range(self.smoothing - 1):
            self._mg_pair(lv, 0)
        self._boundary_sweeps(lv, backward=False)
        K.mg_residual(lv.work, lv.x, lv.b, lv.mdiag, *lv.mc, lv.r)
        nxt = self.levels[level + 1]
        K.restrict(lv.work, lv.r, nxt.b, nxt.mdiag, *lv.factors)
        self.vcycle(level + 1, nxt.b)
        K.prolong_add(lv.work, nxt.x, lv.x, lv.mdiag, *lv.factors)
        self._boundary_sweeps(lv, backward=True)
        for _ in range(self.smoothing):
            self._mg_pair(lv, 1)

    # -- solvers -----------------------------------------------------------------------------------
    def solve(self, method: str, b: np.ndarray, x: np.ndarray, tol: float, max_iterations: int) -> SolveResult:
        """Solve A x = b in place of x (x holds the initial guess, zero on solid and ghost cells)."""
        bnorm = math.sqrt(K.dot(b.size, b.ravel(), b.ravel()))
        if bnorm == 0.0:
            x[...] = 0.0
            return SolveResult(0, 0.0, True)
        solver = {"jacobi": self._jacobi, "sor": self._sor, "cg": self._cg, "mgpcg": self._mgpcg}[method]
        iterations = solver(b, x, tol * bnorm, max_iterations)
        res = self.residual(x, b, self.work["r"]) / bnorm
        if not math.isfinite(res):
            return SolveResult(iterations, res, False)
        return SolveResult(iterations, res, res <= tol)

    def _jacobi(self, b, x, target, cap) -> int:
        lv = self.levels[0]
        tmp = self.work["tmp"]
        tmp[...] = 0.0
        it = 0
        while it < cap:
            n = min(CHECK_EVERY, cap - it)
            for _ in range(n):
                jacobi_sweep(lv.work, x, b, lv.inv_diag, *lv.c, tmp)
                x, tmp = tmp, x
            it += n
            if self.residual(x, b, self.work["r"]) <= target:
                break
        if it % 2 == 1:  # the result sits in the work buffer: copy it back into the caller's array
            tmp[...] = x
        return it

    def _sor(self, b, x, target, cap) -> int:
        lv = self.levels[0]
        it = 0
        while it < cap:
            n = min(CHECK_EVERY, cap - it)
            for _ in range(n):
                self._rb(lv, x, b, 0, self.omega)
                self._rb(lv, x, b, 1, self.omega)
            it += n
            if self.residual(x, b, self.work["r"]) <= target:
                break
        return it

    def _cg(self, b, x, target, cap) -> int:
        return self._pcg(b, x, target, cap, precondition=False)

    def _mgpcg(self, b, x, target, cap) -> int:
        return self._pcg(b, x, target, cap, precondition=True)

    def _pcg(self, b, x, target, cap, precondition: bool) -> int:
        w = self.work
        lv = self.levels[0]
        r, p, q = w["r"], w["p"], w["q"]
        rn = self.residual(x, b, r)
        if rn <= target:
            return 0
        rf, pf, qf, xf = r.ravel(), p.ravel(), q.ravel(), x.ravel()
        if precondition:
            z, rz = self.precondition(r)
            zf = z.ravel()
            K.cast_copy(lv.work, zf, pf)
        else:
            p[...] = r
            rz = rn * rn
        it = 0
        while it < cap:
            pq = K.poisson_apply_dot(lv.work, p, lv.diag, *lv.c, q)  # q = A p and pᵀq in one pass
            if pq <= 0.0 or not math.isfinite(pq):
                break
            alpha = rz / pq
            rr = cg_step(lv.work, xf, rf, pf, qf, alpha)
            it += 1
            if math.sqrt(rr) <= target:
                break
            if precondition:
                z, rz_new = self.precondition(r)
                K.cg_direction(lv.work, pf, zf, rz_new / rz)
            else:
                rz_new = rr
                K.cg_direction(lv.work, pf, rf, rz_new / rz)
            rz = rz_new
        return it
