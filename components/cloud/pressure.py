"""The pressure Poisson problem of the projection (paper eq 28, steps 5–6) and its four solvers.

We solve A φ = -∇·u* with A = -∇² (7-point, cell centred) and φ = (dt/ρ) p, so that u = u* - ∇φ is
divergence free (step 6). Solid cells are excluded (Neumann: no flux through solid faces); outside the
box φ = 0 (the open boundary, Dirichlet), which makes A symmetric positive definite: CG applies and
there is no null space to remove. Arrays are padded by one ghost layer (see ``kernels``).

Solvers (all stop at ‖b - Aφ‖₂ ≤ tol ‖b‖₂ or at the iteration cap, and report the true residual):
``jacobi`` (Jacobi sweeps), ``sor`` (red-black Gauss–Seidel, over-relaxed), ``cg`` (conjugate
gradients) and ``mgpcg`` (CG preconditioned by one symmetric geometric-multigrid V-cycle).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import kernels as K

CHECK_EVERY = 10  # sweeps between residual checks of the stationary solvers (jacobi, sor)
# float32 would do for a preconditioner, but measured no faster here (the kernels are not bandwidth
# bound at these sizes): float64
MG_DTYPE = np.float64
SERIAL_BELOW = 40_000  # cells: smaller multigrid levels run the serial builds of the kernels


@dataclasses.dataclass
class Level:
    """One grid of the multigrid hierarchy (level 0 is the simulation grid). Arrays padded.

    The solvers work on level 0 (``diag``, ``inv_diag``); the multigrid preconditioner on every level
    with its own copies in ``MG_DTYPE`` (``mdiag``, ``minv``, ``x``, ``b``, ``r``).
    """

    diag: np.ndarray      # diagonal of A, 0 on solid cells
    inv_diag: np.ndarray  # 1/diag, 0 on solid cells
    c: tuple[float, float, float]  # off-diagonal couplings 1/h² per axis
    mdiag: np.ndarray
    minv: np.ndarray
    x: np.ndarray
    b: np.ndarray
    r: np.ndarray

    @property
    def serial(self) -> bool:
        return self.diag.size < SERIAL_BELOW


@dataclasses.dataclass(frozen=True)
class SolveResult:
    iterations: int
    residual: float  # relative: ‖b - Aφ‖₂ / ‖b‖₂ (0 when b = 0)
    converged: bool


def _diagonal(fluid: np.ndarray, c) -> np.ndarray:
    """Diagonal of A on the padded grid: Σ over non-solid neighbours (open boundary counts) of 1/h²."""
    nx, ny, nz = fluid.shape
    neighbour_open = np.ones((nx + 2, ny + 2, nz + 2), bool)  # ghost layer: open boundary
    neighbour_open[1:-1, 1:-1, 1:-1] = fluid
    d = np.zeros((nx + 2, ny + 2, nz + 2))
    core = d[1:-1, 1:-1, 1:-1]
    o = neighbour_open
    core += c[0] * (o[:-2, 1:-1, 1:-1].astype(float) + o[2:, 1:-1, 1:-1])
    core += c[1] * (o[1:-1, :-2, 1:-1].astype(float) + o[1:-1, 2:, 1:-1])
    core += c[2] * (o[1:-1, 1:-1, :-2].astype(float) + o[1:-1, 1:-1, 2:])
    core *= fluid
    return d


def _coarsen(fluid: np.ndarray) -> np.ndarray:
    """A coarse cell is fluid when any of its (up to 8) children is."""
    nx, ny, nz = fluid.shape
    padded = np.zeros((nx + nx % 2, ny + ny % 2, nz + nz % 2), bool)
    padded[:nx, :ny, :nz] = fluid
    cx, cy, cz = (s // 2 for s in padded.shape)
    return padded.reshape(cx, 2, cy, 2, cz, 2).any(axis=(1, 3, 5))


class PoissonProblem:
    """A = -∇² on the fluid cells of one grid, with the multigrid hierarchy built once at setup."""

    def __init__(self, fluid: np.ndarray, spacing, *, coarsest: int = 4, smoothing: int = 2,
                 coarse_sweeps: int = 20, omega: float | None = None):
        self.shape = fluid.shape
        self.smoothing = smoothing
        self.coarse_sweeps = coarse_sweeps
        n = max(fluid.shape)
        # the optimal SOR factor of the model Dirichlet problem on the longest axis
        self.omega = omega if omega is not None else 2.0 / (1.0 + math.sin(math.pi / (n + 1)))
        self.levels: list[Level] = []
        h = np.asarray(spacing, float)
        mask = np.asarray(fluid, bool)
        while True:
            c = tuple(float(v) for v in 1.0 / h**2)
            diag = _diagonal(mask, c)
            inv = np.zeros_like(diag)
            np.divide(1.0, diag, out=inv, where=diag > 0)
            z = np.zeros(diag.shape, MG_DTYPE)
            self.levels.append(Level(diag, inv, c, diag.astype(MG_DTYPE), inv.astype(MG_DTYPE),
                                     z, z.copy(), z.copy()))
            if min(mask.shape) <= coarsest or min(mask.shape) < 2:
                break
            mask = _coarsen(mask)
            h = 2.0 * h
        top = self.levels[0]
        self.work = {name: np.zeros_like(top.diag) for name in ("r", "z", "p", "q", "tmp")}

    # -- operators ---------------------------------------------------------------------------------
    def apply(self, x: np.ndarray, out: np.ndarray, level: int = 0) -> None:
        lv = self.levels[level]
        K.poisson_apply(x, lv.diag, *lv.c, out)

    def residual(self, x, b, r, level: int = 0) -> float:
        """r = b - A x; returns ‖r‖₂."""
        lv = self.levels[level]
        kernel = K.poisson_residual_serial if lv.serial else K.poisson_residual
        return math.sqrt(kernel(x, b, lv.diag, *lv.c, r))

    def _rb(self, lv: Level, x, b, color: int, omega: float = 1.0, multigrid: bool = False) -> None:
        kernel = K.redblack_sweep_serial if lv.serial else K.redblack_sweep
        kernel(x, b, lv.minv if multigrid else lv.inv_diag, *lv.c, color, omega)

    def precondition(self, r: np.ndarray, z: np.ndarray) -> None:
        """z = M r: one V-cycle on the residual."""
        top = self.levels[0]
        if r.dtype == MG_DTYPE:
            self.vcycle(r, z, 0)
            return
        K.cast_copy(r.ravel(), top.b.ravel())
        self.vcycle(top.b, top.x, 0)
        K.cast_copy(top.x.ravel(), z.ravel())

    def vcycle(self, b: np.ndarray, x: np.ndarray, level: int = 0) -> None:
        """x ≈ A⁻¹ b by one V-cycle from x = 0 (the level's own arrays); symmetric (red–black pre,
        black–red post smoothing, restriction = Pᵀ/8), so that it is a valid preconditioner for CG."""
        lv = self.levels[level]
        x[...] = 0.0
        if level == len(self.levels) - 1:
            K.symmetric_gauss_seidel(x, b, lv.minv, *lv.c, self.coarse_sweeps)
            return
        for _ in range(self.smoothing):
            self._rb(lv, x, b, 0, multigrid=True)
            self._rb(lv, x, b, 1, multigrid=True)
        (K.poisson_residual_serial if lv.serial else K.poisson_residual)(x, b, lv.mdiag, *lv.c, lv.r)
        nxt = self.levels[level + 1]
        (K.restrict_serial if lv.serial else K.restrict)(lv.r, nxt.b, nxt.mdiag)
        self.vcycle(nxt.b, nxt.x, level + 1)
        (K.prolong_add_serial if lv.serial else K.prolong_add)(nxt.x, x, lv.mdiag)
        for _ in range(self.smoothing):
            self._rb(lv, x, b, 1, multigrid=True)
            self._rb(lv, x, b, 0, multigrid=True)

    # -- solvers -----------------------------------------------------------------------------------
    def solve(self, method: str, b: np.ndarray, x: np.ndarray, tol: float, max_iterations: int) -> SolveResult:
        """Solve A x = b in place of x (x holds the initial guess, zero on solid and ghost cells)."""
        bnorm = math.sqrt(K.dot(b.ravel(), b.ravel()))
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
                K.jacobi_sweep(x, b, lv.inv_diag, *lv.c, tmp)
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
        r, z, p, q = w["r"], w["z"], w["p"], w["q"]
        rn = self.residual(x, b, r)
        if rn <= target:
            return 0
        rf, zf, pf, qf, xf = r.ravel(), z.ravel(), p.ravel(), q.ravel(), x.ravel()
        if precondition:
            self.precondition(r, z)
            p[...] = z
            rz = K.dot(rf, zf)
        else:
            p[...] = r
            rz = rn * rn
        it = 0
        while it < cap:
            self.apply(p, q)
            pq = K.dot(pf, qf)
            if pq <= 0.0 or not math.isfinite(pq):
                break
            alpha = rz / pq
            rr = K.cg_step(xf, rf, pf, qf, alpha)
            it += 1
            if math.sqrt(rr) <= target:
                break
            if precondition:
                self.precondition(r, z)
                rz_new = K.dot(rf, zf)
                K.cg_direction(pf, zf, rz_new / rz)
            else:
                rz_new = rr
                K.cg_direction(pf, rf, rz_new / rz)
            rz = rz_new
        return it
