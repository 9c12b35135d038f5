"""The component contract: ports, parameters, lifecycle, grids, errors.

A component is a class registered under a *kind* (``terrain``, ``stream``, ...) and an *implementation
name* (``sph``, ``replay``, ...). It declares its ports and parameters as class-level data that tools
read without running it, and follows an FMI-like lifecycle driven by the scheduler::

    comp = Cls(params, name)          # params: an instance of Cls.Parameters
    comp.setup(context)               # context.inputs holds the *geometry* inputs (static)
    comp.get_outputs()                # initial outputs, before any step
    comp.compile()                    # JIT-compile (or load from cache) every kernel it will call
    loop over windows:
        comp.set_inputs({...})        # read-only arrays, already converted to the declared units
        comp.do_step(t, dt)           # once per substep; dt = window / n, n from max_dt(); may raise
                                      # EndOfSimulation when the model itself ends the run
        comp.get_outputs(names)       # fresh read-only arrays: never mutated later by the component;
                                      # names: the ports asked for this window (None: all)
        comp.diagnostics()            # per-window scalars (residuals, iterations, counts)
    comp.terminate()

``get_state()`` / ``set_state(state)`` return and restore everything needed to repeat a step
bit-identically (rollback for implicit coupling, checkpoints for resume), the random generator included.
The state is plain data (:mod:`kegon.framework.statedata`: dicts, lists and tuples of numpy arrays,
numbers, strings, bytes), since checkpoints hold no pickled objects.

Layout of a component package (``components/<kind>/``): ``model.py`` holds the component class and its
algorithm, reading like the paper; ``params.py`` and ``ports.py`` hold its parameters and ports where they
are long; ``kernels.py`` (and ``*_kernels.py``) hold the numba kernels: pure functions of arrays and
scalars, every constant an argument, built with :mod:`kegon.framework.numerics`' flags and ``threaded``; ``bench.py``
is its ``kegon bench`` entry. ``__init__.py`` only re-exports the public names.

Inputs: the base :meth:`Component.set_inputs` keeps the latest value of every port in ``input_values``
(a port absent from a window's values keeps its last value). A component that converts an input (dtype,
mask, a shape check against its grid) overrides ``set_inputs``, calls ``super().set_inputs(values)`` and
converts there, once per window; ``do_step`` reads ``input_values`` or those converted arrays, never the
scheduler's.

Conventions: SI units written CF/UDUNITS style (``"m s-1"``, ``"kg m-3"``, ``"1"`` for dimensionless);
z up, gravity (0, 0, -9.81); the wall behind the fall at low x. Dimension names: ``"xyz"`` is a vector
component of size 3; ``"particle"`` is a particle index (its size varies); ``"x", "y", "z"`` are the
axes of a :class:`Grid` (cell centred).
"""

from __future__ import annotations

import dataclasses
import enum
import inspect
import time
from collections.abc import Collection, Mapping
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

GRAVITY = np.array([0.0, 0.0, -9.81])  # m s-2, standard gravity along -z


class KegonError(Exception):
    """Base of kegon's own errors: their message is meant for the user, never a traceback."""


class ScenarioError(KegonError):
    """Bad input: a scenario, a parameter, a connection. Carries every problem found."""

    def __init__(self, problems: list[str] | str):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


class SimulationError(KegonError):
    """A failure during a run: names the component, the step and what to change."""


class KegonWarning(UserWarning):
    """Something the user should know that does not stop the work (issued with ``warnings.warn``; the CLI
    prints it as ``kegon: warning: ...``)."""


class StateUnavailable(SimulationError):
    """A component cannot save or restore its state: no rollback, no checkpoint."""


class EndOfSimulation(Exception):
    """Raised by a component's ``do_step`` when the model ends the simulation itself (an FMU's discard or
    terminate status): the run stops cleanly after the last completed window and says why."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (SIGINT, SIGTERM, SIGHUP) at a window boundary, or at once on a second one.

    ``exit_code`` is 128 + the signal number (130, 143, 129), as a shell reports a process ended by it;
    ``run_dir`` is set by the API to the directory that ``kegon run --resume`` continues.
    """

    def __init__(self, signum: int, run_dir: str | None = None):
        super().__init__(signum)
        self.signum = signum
        self.run_dir = run_dir

    @property
    def signal_name(self) -> str:
        import signal

        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class DataKind(str, enum.Enum):
    """What a port carries."""

    SCALAR = "scalar"  # a 0-d array (or a small fixed-size 1-d array)
    GRID_FIELD = "grid-field"  # an array on a Grid: dims ("x", "y", "z"[, "xyz"])
    PARTICLES = "particles"  # a per-particle array: dims ("particle"[, "xyz"])
    GEOMETRY = "geometry"  # a static Python object (SolidGeometry, Grid): available at setup


@dataclasses.dataclass(frozen=True)
class Display:
    """How viewers (the rerun recording, ``kegon render``) draw a port; every field is optional.

    - ``label``: the name shown in a legend or view title (default: the port's ``long_name`` or name);
    - ``radius`` [m]: the radius of a point of a ``view: points`` port (default: 1.5 screen points in the
      rerun viewer, whatever the zoom);
    - ``color``: (r, g, b) 0-255 of such points when no ``color_by`` colours them (default: a colour
      per port from a fixed palette);
    - ``value_range``: (low, high) of a ``view: volume`` field's colour scale, in the port's units:
      values below ``low`` are not drawn (default: the 1e-3 to 1 fraction of the first nonzero frame's
      maximum), ``log``: whether that scale is logarithmic (default True for volumes);
    - ``opacity``: 0-1 of such points (default 0.5 in ``kegon render``, opaque in rerun; 0 hides them).
    """

    label: str | None = None
    radius: float | None = None
    color: tuple[int, int, int] | None = None
    value_range: tuple[float, float] | None = None
    log: bool | None = None
    opacity: float | None = None

    def __post_init__(self):
        if self.radius is not None and not self.radius > 0:
            raise ValueError(f"Display.radius must be > 0 (got {self.radius!r})")
        if self.color is not None:
            object.__setattr__(self, "color", tuple(int(c) for c in self.color))
            if len(self.color) != 3 or not all(0 <= c <= 255 for c in self.color):
                raise ValueError(f"Display.color is (r, g, b) in 0-255 (got {self.color!r})")
        if self.opacity is not None and not 0.0 <= self.opacity <= 1.0:
            raise ValueError(f"Display.opacity lies in 0-1 (got {self.opacity!r})")
        if self.value_range is not None:
            lo, hi = (float(v) for v in self.value_range)
            if not lo < hi or (self.log is not False and lo <= 0):
                raise ValueError(
                    f"Display.value_range needs low < high (and low > 0 on a log scale): got {self.value_range!r}"
                )
            object.__setattr__(self, "value_range", (lo, hi))


@dataclasses.dataclass(frozen=True)
class Port:
    """A declared input or output.

    ``group`` (particles only) names the particle set the array belongs to: arrays of one group share
    the ``particle`` dimension and are written together as one ragged snapshot.
    ``lag`` (inputs only) makes the input read the value the producer published at the end of the
    previous coupling window: this breaks a feedback loop (the paper's B6: the air velocity for the
    next time step). Before the producer's first window the value is ``initial`` if stated, else the
    producer's output right after its setup.
    ``view`` is a hint for viewers: ``"points"`` (positions), ``"volume"`` (a density on a grid),
    ``"scalar"`` (a time series) or ``None``; ``color_by`` names a port of the same group.
    ``labels`` names the entries along the port's last dimension (``("x-", "x+", ...)`` for a
    ``"face"`` dimension); a last dimension ``"xyz"`` is labelled ``x, y, z`` without saying so. Output
    writes them as a CF label variable.
    ``attrs`` are further CF attributes of the recorded variable, e.g. ``{"flag_values": (0, 1, 2),
    "flag_meanings": "main free_surface isolated"}`` on a class port (flag values are written in the
    port's dtype).
    ``display`` (a :class:`Display`, optional) tells viewers how to draw the port: its label, a point
    radius and colour, the value range of a colour scale; the viewers' defaults apply where it is None.
    """

    name: str
    kind: DataKind
    units: str = "1"
    dtype: str = "float64"
    dims: tuple[str, ...] = ()
    description: str = ""
    required: bool = True
    lag: bool = False
    initial: float | None = None
    group: str | None = None
    long_name: str | None = None
    standard_name: str | None = None
    view: str | None = None
    color_by: str | None = None
    labels: tuple[str, ...] = ()
    attrs: Mapping[str, Any] = dataclasses.field(default_factory=dict, hash=False, compare=False)
    display: Display | None = None

    def __post_init__(self):
        object.__setattr__(self, "kind", DataKind(self.kind))
        object.__setattr__(self, "dims", tuple(self.dims))
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "attrs", dict(self.attrs))
        flags = self.attrs.get("flag_values")
        if flags is not None and len(tuple(flags)) != len(str(self.attrs.get("flag_meanings", "")).split()):
            raise ValueError(
                f"port {self.name}: flag_values {tuple(flags)} and flag_meanings "
                f"{self.attrs.get('flag_meanings')!r} differ in number"
            )

    @property
    def is_static(self) -> bool:
        return self.kind is DataKind.GEOMETRY


def scalar(name: str, units: str = "1", **kw) -> Port:
    return Port(name, DataKind.SCALAR, units, **kw)


def grid_field(name: str, units: str = "1", *, vector: bool = False, dtype: str = "float32", **kw) -> Port:
    dims = ("x", "y", "z", "xyz") if vector else ("x", "y", "z")
    return Port(name, DataKind.GRID_FIELD, units, dtype=dtype, dims=dims, **kw)


def particles(name: str, units: str = "1", *, group: str, vector: bool = False, dtype: str = "float64", **kw) -> Port:
    dims = ("particle", "xyz") if vector else ("particle",)
    return Port(name, DataKind.PARTICLES, units, dtype=dtype, dims=dims, group=group, **kw)


def geometry(name: str, description: str = "", **kw) -> Port:
    return Port(name, DataKind.GEOMETRY, "1", dtype="object", description=description, **kw)


class Parameters(BaseModel):
    """Base of every component's parameters: frozen, unknown keys rejected.

    Declare fields with :func:`param` so that the units sit in the JSON schema.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")


# The base under a second name, for the annotations in Component, whose class attribute shadows it.
_BaseParameters = Parameters


def param(default: Any = ..., *, units: str = "1", description: str = "", **constraints) -> Any:
    """A parameter field with its SI units in the schema, e.g. ``param(0.79, units="1", gt=0, lt=1)``."""
    return Field(default, description=description, json_schema_extra={"units": units}, **constraints)


@dataclasses.dataclass(frozen=True)
class Grid:
    """A cell-centred box grid: ``shape`` cells of size ``spacing`` [m] starting at corner ``lo`` [m]."""

    shape: tuple[int, int, int]
    lo: tuple[float, float, float]
    spacing: tuple[float, float, float]

    @classmethod
    def over_box(cls, lo, hi, shape) -> Grid:
        lo = np.asarray(lo, float)
        hi = np.asarray(hi, float)
        shape = tuple(int(n) for n in shape)
        spacing = (hi - lo) / np.asarray(shape, float)
        return cls(shape, tuple(lo.tolist()), tuple(spacing.tolist()))

    @property
    def hi(self) -> np.ndarray:
        return np.asarray(self.lo) + np.asarray(self.spacing) * np.asarray(self.shape)

    def centers(self, axis: int) -> np.ndarray:
        """Cell-centre coordinates along ``axis`` [m]."""
        return self.lo[axis] + (np.arange(self.shape[axis]) + 0.5) * self.spacing[axis]

    def coordinates(self) -> dict[str, np.ndarray]:
        return {"x": self.centers(0), "y": self.centers(1), "z": self.centers(2)}

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.spacing))


@dataclasses.dataclass(frozen=True)
class Rock:
    """The landmarks of a rock block in front of the basin [m] (the paper's Fig. 3)."""

    toe_x: float  # x of the foot of its front face, on the basin floor
    crest_x: float  # x of its front top edge
    back_x: float  # x of its back face
    top_z: float  # z of its top
    slope_deg: float  # inclination of the front face from the horizontal [degree]


@runtime_checkable
class SolidGeometry(Protocol):
    """What a terrain publishes on its geometry port (static, available at setup).

    Signed distance ``d`` [m] is negative inside solid and positive in the air; the normal is the
    unit gradient of ``d`` (it points out of the solid). The landmarks are declared, so that consumers
    (the stream's lip, the measures' crest) need not guess them.
    """

    lo: np.ndarray  # (3,) domain corner [m]
    hi: np.ndarray  # (3,) opposite corner [m]
    lip: np.ndarray  # (3,) centre of the lip edge, where the water leaves the wall [m]
    pool_level: float  # z of the pool surface in the basin [m]
    floor_level: float  # z of the basin floor [m]
    wall_face_x: float  # x of the wall face the water falls along [m]
    rock: Rock | None  # the block in front of the basin; None when there is none

    def signed_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n,3) points [m] -> distances (n,) [m] and outward unit normals (n,3)."""

    def occupancy(self, grid: Grid) -> np.ndarray:
        """bool (nx,ny,nz): True where the cell centre lies in solid."""

    def sdf_on(self, grid: Grid) -> np.ndarray:
        """float (nx,ny,nz) signed distance at cell centres [m]."""

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (nv,3) [m], triangles (nt,3) int) for viewing."""


@dataclasses.dataclass
class Context:
    """What the scheduler hands a component at setup."""

    name: str  # the component's name in the scenario
    rng: np.random.Generator  # seeded from the scenario seed and the name
    window: float  # coupling window [s]
    t_start: float = 0.0  # [s]
    t_end: float = 0.0  # [s]
    inputs: Mapping[str, Any] = dataclasses.field(default_factory=dict)  # static (geometry) inputs


def readonly(array: Any, copy: bool = True) -> np.ndarray:
    """An array consumers cannot write to. ``copy=False`` freezes a fresh array in place."""
    out = np.array(array, copy=True) if copy else np.asarray(array)
    out.flags.writeable = False
    return out


class PhaseTimer:
    """Wall seconds per phase of the step, accumulated: ``with timer("density"): ...`` (phases do not nest)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._name, self._t0 = "", 0.0

    def __call__(self, name: str) -> PhaseTimer:
        self._name = name
        return self

    def __enter__(self):
        self._t0 = time.perf_counter()

    def __exit__(self, *exc):
        self.seconds[self._name] = self.seconds.get(self._name, 0.0) + time.perf_counter() - self._t0


class Component:
    """Base class of every component. Subclasses set the class attributes and override the lifecycle.

    A subclass whose ports depend on its parameters overrides :meth:`ports`.
    """

    kind: ClassVar[str] = ""
    impl: ClassVar[str] = ""
    Parameters: ClassVar[type[Parameters]] = Parameters
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()

    def __init__(self, params: _BaseParameters | None = None, name: str | None = None):
        self.params = params if params is not None else self.Parameters()
        self.name = name or self.kind
        self.input_values: dict[str, Any] = {}

    @classmethod
    def check(cls, params: _BaseParameters, static_inputs: Mapping[str, Any]) -> list[str]:
        """Problems that can be known before the run (a lip outside the domain, a grid the terrain
        seals, ...), each a sentence naming the parameter, its value and the remedy. ``kegon validate``
        (every ``api.load``) reports them all with exit code 2. ``static_inputs`` holds the geometry
        inputs whose producers need no inputs of their own (the terrain's ``solid``); others are absent.
        A component also raises these as ScenarioError at setup, through the same code."""
        return []

    @classmethod
    def ports(cls, params: _BaseParameters) -> tuple[tuple[Port, ...], tuple[Port, ...]]:
        """(inputs, outputs) for these parameters."""
        return tuple(cls.inputs), tuple(cls.outputs)

    @classmethod
    def port_notes(cls, params: _BaseParameters) -> list[str]:
        """What a user should know about the ports, e.g. model variables that could not become ports."""
        return []

    # -- lifecycle ---------------------------------------------------------------------------------
    def setup(self, context: Context) -> None:
        self.context = context

    def set_inputs(self, values: Mapping[str, Any]) -> None:
        self.input_values.update(values)

    def do_step(self, t: float, dt: float) -> None:
        raise NotImplementedError

    def get_outputs(self, names: Collection[str] | None = None) -> dict[str, Any]:
        """The output ports' values: every port when ``names`` is None, else at least the named ones.

        As FMI's getters take the variables asked for: the scheduler asks every window for the ports
        other components read, and for every port before a frame is written or a run returns
        (:class:`~kegon.framework.scheduler.Simulation`), so a component may skip the ports that cost
        time to build and nobody reads in between (the stream's and the spray's particle copies). A
        component whose ``get_outputs`` takes no argument is always asked for all of them."""
        return {}

    def get_state(self) -> dict[str, Any]:
        return {}

    def set_state(self, state: Mapping[str, Any]) -> None:
        pass

    def compile(self) -> None:
        """Compile, or load from numba's cache, every kernel the component will call in this run, so
        that no kernel compiles mid-run.

        Called once per run after :meth:`setup` (and, on resume, after :meth:`set_state`), before the
        first window, under the "compiling kernels" message; its time is reported apart from the
        windows' (``compile_s`` in summary.json), so that progress, ETA and per-window wall times
        exclude it. Calling a kernel on small arrays of the dtypes and dimensions the run uses is
        enough; the call must leave the component's state unchanged. Default: nothing.
        """

    def max_dt(self) -> float | None:
        """Largest stable step [s] from the current state, or None for unconditionally stable."""
        return None

    def diagnostics(self) -> dict[str, float]:
        """Scalars describing the last window (residuals, iterations, counts): recorded per window."""
        return {}

    def timings(self) -> dict[str, float]:
        """Wall seconds spent in each phase of the step since setup (a :class:`PhaseTimer`'s totals),
        for the component's benchmark. Default: none."""
        return {}

    def terminate(self) -> None:
        pass


def takes_names(comp: Component) -> bool:
    """Whether ``comp.get_outputs`` takes the names of the ports asked for (:meth:`Component.get_outputs`)."""
    try:
        return bool(inspect.signature(comp.get_outputs).parameters)
    except (TypeError, ValueError):  # a callable without a signature: ask for everything
        return False
