"""The operators of Stable Fluids on a MAC grid, as readable functions over the numba kernels.

``MacGrid`` holds the masks; ``advect`` (semi-Lagrangian or MacCormack), ``diffuse`` (implicit
viscosity) and ``project`` are the paper's steps 3, 4 and 5–6. Each takes ``dt`` [s].
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import advection_kernels as A
from . import kernels as K
from .pressure import PoissonProblem, SolveResult

CELL = (0.5, 0.5, 0.5)  # storage offsets of a cell-centred field
FACE = ((0.0, 0.5, 0.5), (0.5, 0.0, 0.5), (0.5, 0.5, 0.0))  # of u, v, w


@dataclasses.dataclass
class MacGrid:
    """Cells and faces of the staggered grid: ``fluid`` per cell, ``open`` per face (1.0 / 0.0).

    A face is open when neither cell beside it is solid (a box face counts its outside as air).
    """

    shape: tuple[int, int, int]
    spacing: tuple[float, float, float]
    fluid: np.ndarray  # float64 (nx, ny, nz)
    open: tuple[np.ndarray, np.ndarray, np.ndarray]

    @classmethod
    def from_fluid(cls, fluid: np.ndarray, spacing) -> MacGrid:
        fluid = np.asarray(fluid, bool)
        faces = []
        for axis in range(3):
            pad = [(0, 0)] * 3
            pad[axis] = (1, 1)
            f = np.pad(fluid, pad, constant_values=True)  # outside the box: open air
            lo = [slice(None)] * 3
            hi = [slice(None)] * 3
            lo[axis] = slice(0, -1)
            hi[axis] = slice(1, None)
            faces.append(np.ascontiguousarray(f[tuple(lo)] & f[tuple(hi)], dtype=np.float64))
        return cls(
            tuple(fluid.shape),
            tuple(float(h) for h in spacing),
            np.ascontiguousarray(fluid, dtype=np.float64),
            tuple(faces),
        )

    def zeros_faces(self) -> list[np.ndarray]:
        return [np.zeros_like(o) for o in self.open]

    @property
    def inv_spacing(self) -> tuple[float, float, float]:
        return tuple(1.0 / h for h in self.spacing)


class Advector:
    """Step 3: q_new(x) = q(x - u dt), semi-Lagrangian, or MacCormack with the min/max limiter."""

    def __init__(self, scheme: str, rk2: bool, spacing):
        self.scheme = scheme
        self.rk2 = rk2
        self.spacing = tuple(float(h) for h in spacing)
        self._work: dict[tuple, list[np.ndarray]] = {}

    def _buffers(self, shape) -> list[np.ndarray]:
        """Work arrays per field shape: the stencil bounds, and for MacCormack the two passes."""
        if shape not in self._work:
            count = 2 if self.scheme == "semi-lagrangian" else 5
            self._work[shape] = [np.zeros(shape) for _ in range(count)]
        return self._work[shape]

    def _ones(self, shape) -> np.ndarray:
        key = ("ones", shape)
        if key not in self._work:
            self._work[key] = [np.ones(shape)]
        return self._work[key][0]

    def __call__(
        self,
        q: np.ndarray,
        offsets,
        velocity,
        dt: float,
        out: np.ndarray,
        outside_zero: bool = False,
        mask: np.ndarray | None = None,
    ) -> None:
        """out = q advected by ``velocity`` over dt, times ``mask`` (1.0 / 0.0, q's shape) if given."""
        buffers = self._buffers(q.shape)
        qmin, qmax = buffers[0], buffers[1]
        if self.scheme == "semi-lagrangian":
            keep = self._ones(q.shape) if mask is None else mask
            self._trace(q, offsets, velocity, dt, outside_zero, keep, out, qmin, qmax, False)
            return
        ones = self._ones(q.shape)
        forward, backward, scratch = buffers[2:]
        # MacCormack: forward step, backward step of the result, half the round-trip error back
        self._trace(q, offsets, velocity, dt, outside_zero, ones, forward, qmin, qmax, True)
        # (the backward trace leaves through outflow faces: it extrapolates, never samples clean air)
        self._trace(forward, offsets, velocity, -dt, False, ones, backward, scratch, scratch, False)
        A.maccormack_correct(
            q.size, forward.ravel(), q.ravel(), backward.ravel(), qmin.ravel(), qmax.ravel(), out.ravel()
        )
        if mask is not None:
            A.multiply(q.size, out.ravel(), mask.ravel())

    def _trace(self, q, offsets, velocity, dt, outside_zero, mask, out, qmin, qmax, bounds) -> None:
        """One semi-Lagrangian pass: out = q at the departure points, times ``mask``; with ``bounds`` the
        min and max of the samples each value blends go into qmin, qmax."""
        kernel = A.advect_midpoint if self.rk2 else A.advect
        kernel(q.size, q, *offsets, *velocity, *self.spacing, dt, outside_zero, mask, out, qmin, qmax, bounds)


@dataclasses.dataclass(frozen=True)
class DiffuseResult:
    skipped: bool
    iterations: int
    residual: float  # max |q0 - (1 - ν dt ∇²) q| / max |q0|


def diffuse(
    grid: MacGrid, faces: list[np.ndarray], nu: float, dt: float, *, skip_below: float, tol: float, max_iterations: int
) -> DiffuseResult:
    """Step 4: (1 - ν dt ∇²) u3 = u2 per face component, red-black Gauss–Seidel in place.

    Skipped when ν dt / h² < ``skip_below`` on every axis (then the correction is below that fraction
    of the velocity's second difference: negligible).
    """
    alphas = tuple(nu * dt / h**2 for h in grid.spacing)
    if max(alphas) < skip_below:
        return DiffuseResult(True, 0, 0.0)
    worst_res, worst_it = 0.0, 0
    for q, open_face in zip(faces, grid.open):
        q0 = q.copy()
        scale = float(np.abs(q0).max())
        if scale == 0.0:
            continue
        it, res = 0, np.inf
        while it < max_iterations:
            K.viscous_sweep(q.size, q, q0, open_face, *alphas, 0)
            K.viscous_sweep(q.size, q, q0, open_face, *alphas, 1)
            it += 1
            if it % 4 == 0 or it == max_iterations:
                res = K.viscous_residual(q.size, q, q0, open_face, *alphas) / scale
                if res <= tol:
                    break
        worst_res, worst_it = max(worst_res, res), max(worst_it, it)
    return DiffuseResult(False, worst_it, worst_res)


class Projector:
    """Steps 5–6: solve A φ = -∇·u (eq 28, φ = dt p / ρ), then u <- u - ∇φ."""

    def __init__(self, grid: MacGrid, *, coarsest: int = 4, smoothing: int = 2, omega: float | None = None):
        self.grid = grid
        self.poisson = PoissonProblem(grid.fluid > 0, grid.spacing, coarsest=coarsest, smoothing=smoothing, omega=omega)
        self.rhs = np.zeros_like(self.poisson.levels[0].diag)
        self.phi = np.zeros_like(self.rhs)

        self.divergence_before = 0.0  # max |∇·u| before the last projection [s-1]
        self.max_speed = 0.0  # max |face velocity| after it [m s-1]

    def divergence_rhs(self, faces) -> np.ndarray:
        self.divergence_before = float(
            K.negative_divergence(self.rhs.size, *faces, *self.grid.inv_spacing, self.poisson.levels[0].diag, self.rhs)
        )
        return self.rhs

    def __call__(self, faces, method: str, tol: float, max_iterations: int, warm_start: bool = True) -> SolveResult:
        """Project ``faces`` in place; ``divergence_before`` then holds max |∇·u| before it and
        ``max_speed`` the largest face velocity component after it."""
        rhs = self.divergence_rhs(faces)
        if not warm_start:
            self.phi[...] = 0.0
        result = self.poisson.solve(method, rhs, self.phi, tol, max_iterations)
        self.max_speed = float(
            max(K.subtract_gradient(self.phi.size, *faces, self.phi, *self.grid.inv_spacing, *self.grid.open))
        )
        return result

    def max_divergence(self, faces) -> float:
        return float(K.max_abs_divergence(self.grid.fluid.size, *faces, *self.grid.inv_spacing, self.grid.fluid))
