"""kegon.framework: the coupling machinery. It knows no physics and never imports kegon.components."""

import os as _os

# kegon's kernels run on Python threads (numerics.threaded), but numba.get_num_threads(), which they ask,
# starts numba's own pool, and a user's parallel=True kernel would run on it. Its OpenMP threads
# busy-wait between parallel regions by default; on a shared 2-core machine that waiting multiplies the
# step time under load. Passive waiting costs nothing when idle. An explicit setting in the environment wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "passive")
# numba takes TBB when a libtbb is on the system (Debian's OpenVDB brings one): its workers spin in
# sched_yield: launches are slow under load and the process can spin for minutes at exit.
# OpenMP is the layer these settings and kegon's timings are for; an explicit setting wins.
_os.environ.setdefault("NUMBA_THREADING_LAYER", "omp")
if "numba" in __import__("sys").modules:  # imported before kegon: its configuration was read already
    import numba as _numba

    _numba.config.THREADING_LAYER = _os.environ["NUMBA_THREADING_LAYER"]  # type: ignore[attr-defined]

from .core import (
    GRAVITY,
    Component,
    Context,
    DataKind,
    EndOfSimulation,
    Grid,
    Interrupted,
    KegonError,
    Parameters,
    Port,
    ScenarioError,
    SimulationError,
    SolidGeometry,
    geometry,
    grid_field,
    param,
    particles,
    readonly,
    scalar,
)

__all__ = [
    "GRAVITY",
    "Component",
    "Context",
    "DataKind",
    "EndOfSimulation",
    "Grid",
    "Interrupted",
    "KegonError",
    "Parameters",
    "Port",
    "ScenarioError",
    "SimulationError",
    "SolidGeometry",
    "geometry",
    "grid_field",
    "param",
    "particles",
    "readonly",
    "scalar",
]
