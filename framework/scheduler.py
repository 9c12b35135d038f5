"""The coupling scheduler: windows on an integer clock, three coupling schemes, observers.

Time is the integer count ``k`` of completed windows; ``t = start + k * window`` (never ``t += dt``).
Inside a window a component takes ``n`` equal substeps, ``n = ceil(window / max_dt)``, so its dt is an
integer divisor of the window. Exchanged arrays are read-only, so keeping the previous window's values
is a shallow copy of the published dictionaries. A window publishes the ports other components read;
the window before a frame, and a run that returns or stops, every port (:meth:`Component.get_outputs`).

Schemes:
- ``gauss-seidel``: components step in order; an input reads this window's value if its producer has
  already stepped, else (and on lagged edges) the previous window's;
- ``jacobi``: every input reads the previous window's value;
- ``implicit``: the window is repeated, each component rolled back with ``set_state``, until the
  exchanged values change by less than the tolerance between two iterations (every edge, lagged ones
  included, reads the latest iterate).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import compilefork, guard
from .core import Component, Context, DataKind, EndOfSimulation, Interrupted, KegonError, SimulationError, takes_names
from .graph import Edge, Plan
from .jitwatch import Compilation, CompileWatch
from .scenario import MAX_SUBSTEPS, Scenario


@dataclasses.dataclass
class WindowRecord:
    """What happened in the last window."""

    k: int = 0
    wall: dict[str, float] = dataclasses.field(default_factory=dict)  # s, per component
    substeps: dict[str, int] = dataclasses.field(default_factory=dict)
    diagnostics: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    iterations: int = 1
    residual: float = 0.0
    overhead: float = 0.0  # s spent by the scheduler itself (gathering, conversions, guards)
    compiled: list[tuple[str, Compilation]] = dataclasses.field(default_factory=list)  # mid-run JIT


def substep_count(window: float, max_dt: float | None) -> int:
    """Substeps of a window: the fewest equal steps no longer than ``max_dt`` (None: one step).
    A ``max_dt`` that is not a positive finite number is a ValueError."""
    if max_dt is None:
        return 1
    if not (max_dt > 0 and math.isfinite(max_dt)):
        raise ValueError(f"max_dt() returned {max_dt!r}")
    return max(1, math.ceil(window / max_dt - 1e-9))


class Observer:
    """Watches the scheduler; output and visualisation are observers (components do no I/O).

    ``sim.published`` holds every port of every component in ``start``, ``on_frame``, ``on_interrupt``
    and ``finish``; in ``on_window`` only the ports other components read, unless the observer sets
    ``reads_every_window`` (then every window publishes every port)."""

    reads_every_window = False

    def start(self, sim: Simulation) -> None: ...
    def on_compile_start(self, sim: Simulation) -> None: ...  # before the components compile their kernels
    def on_compiled(self, sim: Simulation) -> None: ...  # after: sim.compile_wall holds the times
    def on_window(self, sim: Simulation) -> None: ...
    def on_frame(self, sim: Simulation, frame: int) -> None: ...
    def on_interrupt(self, sim: Simulation) -> None: ...  # the run stops at this window boundary
    def finish(self, sim: Simulation, completed: bool) -> None: ...


class Simulation:
    def __init__(
        self,
        scenario: Scenario,
        plan: Plan,
        observers: Sequence[Observer] = (),
        scheme: str | None = None,
        fork_compile: bool = False,
    ):
        self.scenario = scenario
        # compile in a forked child while setting up (compilefork); off for in-process uses such as tests
        self._pre = compilefork.Precompiler(list(plan.setup_order) if fork_compile else [])
        self.plan = plan
        self.scheme = scheme or scenario.coupling.scheme
        self.observers = list(observers)
        self.window = scenario.time.window
        self.start = scenario.time.start
        self.n_windows = scenario.time.n_windows
        self.frame_windows = scenario.frame_windows
        self.components: dict[str, Component] = {}
        self.initial: dict[str, dict[str, Any]] = {}
        self.published: dict[str, dict[str, Any]] = {}
        self.previous: dict[str, dict[str, Any]] = {}
        self.k = 0
        self.wall_total: dict[str, float] = {}
        self.overhead_total = 0.0
        self.compile_wall: dict[str, float] = {}  # s of JIT compilation per component, apart from wall_total
        self.compiled_midrun: list[tuple[int, str, Compilation]] = []  # (window, component, compilation)
        self._jit = CompileWatch()
        self._compiled = False
        self.record = WindowRecord()
        self._inputs = {n: plan.inputs_of(n) for n in plan.nodes}
        self._reads = self._plan_reads()
        self._exchanged_ports = {n: {e.src_port for e in plan.edges if e.src == n and not e.static} for n in plan.nodes}
        self._full_every_window = any(obs.reads_every_window for obs in self.observers)
        self._takes_names: dict[str, bool] = {}  # whether get_outputs takes the ports asked for
        self._all_published = True  # False after a window that published only the exchanged ports
        self._ready = False
        self.stop_signal: int | None = None  # set (by a signal handler) to stop at the next window boundary
        self.ended: str | None = None  # why a component ended the run itself (EndOfSimulation)
        self._closed = False

    # -- clock ---------------------------------------------------------------------------------------
    def time_of(self, k: int) -> float:
        return self.start + k * self.window

    @property
    def t(self) -> float:
        return self.time_of(self.k)

    @property
    def frame(self) -> int:
        return self.k // self.frame_windows

    # -- setup ---------------------------------------------------------------------------------------
    def setup(self) -> None:
        seeds = np.random.SeedSequence(self.scenario.seed)
        names = list(self.scenario.components)
        children = dict(zip(names, seeds.spawn(len(names))))
        for name in self.plan.setup_order:
            node = self.plan.nodes[name]
            comp = node.cls(node.params, name)
            static = {e.dst_port: self.published[e.src][e.src_port] for e in self._inputs[name] if e.static}
            ctx = Context(
                name=name,
                rng=np.random.default_rng(children[name]),
                window=self.window,
                t_start=self.start,
                t_end=self.scenario.time.end,
                inputs=static,
            )
            t0 = time.perf_counter()
            try:
                with self._jit.watching() as jit:
                    comp.setup(ctx)
                    self.published[name] = dict(comp.get_outputs())
            except BaseException as exc:
                guard.terminate_quietly(comp)  # what it set up so far (an FMU's extraction directory) goes
                if isinstance(exc, (KegonError, KeyboardInterrupt)) or not isinstance(exc, Exception):
                    raise  # a ScenarioError found at setup stays a scenario error (exit code 2)
                raise SimulationError(
                    f"{name} ({node.kind}.{node.impl}) failed in setup: {type(exc).__name__}: {exc}"
                ) from exc
            jit_s = sum(c.seconds for c in jit)
            self.compile_wall[name] = jit_s
            self.wall_total[name] = time.perf_counter() - t0 - jit_s
            self.components[name] = comp
            self._takes_names[name] = takes_names(comp)
            if self._jit.done:  # numba's cache is cold: compile this one while the next sets up
                self._pre.offer(name, functools.partial(self._compile_one, name))
        self.initial = {n: dict(v) for n, v in self.published.items()}
        self.previous = {n: dict(v) for n, v in self.published.items()}
        self._ready = True

    def compile_kernels(self) -> None:
        """Every component's :meth:`Component.compile`, timed apart from the windows (once per run)."""
        if self._compiled:
            return
        self._notify("on_compile_start")
        t0 = time.perf_counter()
        with self._jit.watching():
            guard.compile()  # the scheduler's own kernel
        pre, wall = self._pre, {"(scheduler)": time.perf_counter() - t0}  # named as in the wall-time table
        remaining = [name for name in self.components if name not in pre.given]
        try:
            while remaining:  # the parent from the front, a child (when idle and the cache cold) from the back
                last, cold = remaining[-1], bool(self._jit.done)
                if len(remaining) > 1 and cold and pre.offer(last, functools.partial(self._compile_one, last)):
                    remaining.pop()
                    continue
                name = remaining.pop(0)
                t0 = time.perf_counter()
                with self._jit.watching():
                    self._compile_one(name)
                wall[name] = time.perf_counter() - t0
            pre.finish()
        except BaseException:
            pre.abort()
            raise
        for name in pre.given:  # their kernels are in numba's cache now: this loads them
            t0 = time.perf_counter()
            self._compile_one(name)
            wall[name] = pre.share_of_wait(name) + time.perf_counter() - t0
        for name, seconds in wall.items():
            self.compile_wall[name] = self.compile_wall.get(name, 0.0) + seconds
        self._compiled = True
        self._notify("on_compiled")

    def _compile_one(self, name: str) -> None:
        try:
            self.components[name].compile()
        except (SimulationError, KeyboardInterrupt):
            raise
        except Exception as exc:
            node = self.plan.nodes[name]
            raise SimulationError(
                f"{name} ({node.kind}.{node.impl}) failed to compile its kernels: {type(exc).__name__}: {exc}"
            ) from exc

    @property
    def compiled_aside(self) -> list[str]:
        """Components whose kernels a forked child compiled (compilefork): their compile_wall is the wait."""
        return list(self._pre.given)

    @property
    def compilations(self) -> list[Compilation]:
        """Every kernel numba compiled in this process so far (none when the cache served them all)."""
        return list(self._jit.done)

    @property
    def compile_total(self) -> float:
        return sum(self.compile_wall.values())

    # -- inputs --------------------------------------------------------------------------------------
    def _plan_reads(self) -> dict[str, tuple[list[tuple[Edge, bool]], list[tuple[Edge, bool]]]]:
        """Where each input is read from, decided once from the scheme and the step order: per
        component, (edge, read this window's output?) for the first sweep of a window and for the
        further sweeps of the implicit scheme. Lagged edges, and under gauss-seidel the outputs of
        components stepped later, are the previous window's; under jacobi every input is."""
        reads = {}
        for position, name in enumerate(self.plan.step_order):
            before = set(self.plan.step_order[:position])
            edges = [e for e in self._inputs[name] if not e.static]
            first = [(e, self.scheme != "jacobi" and not e.lag and e.src in before) for e in edges]
            later = [(e, True) for e in edges] if self.scheme == "implicit" else first
            reads[name] = (first, later)
        return reads

    def gather(self, name: str, iteration: int) -> dict[str, Any]:
        """The inputs of ``name`` for sweep ``iteration`` of this window, converted to its units."""
        out = {}
        for e, current in self._reads[name][0 if iteration == 0 else 1]:
            if current:
                value = self.published[e.src][e.src_port]
            elif e.lag and e.initial is not None and self.k == 0:  # a lagged edge's value before any window
                value = np.full_like(np.asarray(self.previous[e.src][e.src_port]), e.initial)
                value.flags.writeable = False
            else:
                value = self.previous[e.src][e.src_port]
            out[e.dst_port] = e.convert(value)
        return out

    # -- stepping ------------------------------------------------------------------------------------
    def substeps(self, name: str, comp: Component) -> int:
        max_dt = comp.max_dt()
        try:
            n = substep_count(self.window, max_dt)
        except ValueError as exc:
            raise SimulationError(f"{name}: {exc} at window {self.k}; the component's state is not usable") from None
        if n > MAX_SUBSTEPS:
            raise SimulationError(
                f"{name}: needs {n} substeps per {self.window} s window "
                f"(stable dt {max_dt:.3g} s); shorten time.window or change its parameters"
            )
        return n

    def step_component(self, name: str, inputs: dict[str, Any], all_ports: bool = True) -> None:
        """One window of component ``name``; it publishes every port when ``all_ports``, else (if its
        ``get_outputs`` takes the names) at least the ports other components read."""
        comp = self.components[name]
        names = None if all_ports or not self._takes_names[name] else self._exchanged_ports[name]
        t0 = time.perf_counter()
        try:
            with self._jit.watching() as jit:
                comp.set_inputs(inputs)
                n = self.substeps(name, comp)
                for j in range(n):
                    # t from the integer clock: start + (k + j/n) * window
                    comp.do_step(self.start + (self.k + j / n) * self.window, self.window / n)
                outputs = dict(comp.get_outputs() if names is None else comp.get_outputs(names))
        except EndOfSimulation as exc:
            self.ended = f"{name} ended the simulation at t = {self.t:g} s (window {self.k}): {exc}"
            raise
        except SimulationError:
            raise
        except Exception as exc:
            node = self.plan.nodes[name]
            raise SimulationError(
                f"{name} ({node.kind}.{node.impl}) failed at window {self.k} "
                f"(t = {self.t:g} s): {type(exc).__name__}: {exc}"
            ) from exc
        jit_s = sum(c.seconds for c in jit)  # a kernel compiled mid-run: compile time, not the window's work
        if jit:
            self.compile_wall[name] = self.compile_wall.get(name, 0.0) + jit_s
            self.record.compiled += [(name, c) for c in jit]
            self.compiled_midrun += [(self.k, name, c) for c in jit]
        wall = time.perf_counter() - t0 - jit_s
        self.record.wall[name] = self.record.wall.get(name, 0.0) + wall
        self.record.substeps[name] = n
        self.published[name] = outputs

    def publish_all(self) -> None:
        """After a window that published only the exchanged ports, every port of the components that
        take the names (the same state: the values that window would have published)."""
        if self._all_published:
            return
        for name, comp in self.components.items():
            if self._takes_names[name]:
                t0 = time.perf_counter()
                self.published[name] = dict(comp.get_outputs())
                self.wall_total[name] = self.wall_total.get(name, 0.0) + time.perf_counter() - t0
        self._all_published = True

    def check_finite(self, name: str, all_ports: bool = True) -> None:
        """The run-time guard (:mod:`~kegon.framework.guard`): no NaN or Inf in the exchanged ports of
        ``name`` every window; before a frame is written, in any port."""
        when = f"after window {self.k} (t = {self.t:g} to {self.time_of(self.k + 1):g} s)"
        only = None if all_ports else self._exchanged_ports[name]
        guard.check_outputs(name, self.plan.nodes[name].outputs, self.published[name], only, when)

    def _sweep(self, iteration: int) -> None:
        k = self.k + 1
        frame_follows = k % self.frame_windows == 0 or k >= self.n_windows
        all_ports = frame_follows or self._full_every_window
        self._all_published = all_ports
        for name in self.plan.step_order:
            g0 = time.perf_counter()
            inputs = self.gather(name, iteration)
            self.record.overhead += time.perf_counter() - g0
            self.step_component(name, inputs, all_ports)
            g0 = time.perf_counter()
            self.check_finite(name, all_ports=frame_follows)
            self.record.overhead += time.perf_counter() - g0

    def _exchanged(self) -> list[tuple[Edge, np.ndarray]]:
        return [(e, self.published[e.src][e.src_port]) for e in self.plan.edges if not e.static]

    def step_window(self) -> WindowRecord:
        if not self._ready:
            raise SimulationError("call setup() before stepping")
        self.record = WindowRecord(k=self.k)
        if self.scheme == "implicit":
            self._implicit_window()
        else:
            self._sweep(0)
        for name in self.plan.step_order:
            t0 = time.perf_counter()  # a component's diagnostics are its own work, not the scheduler's
            self.record.diagnostics[name] = dict(self.components[name].diagnostics())
            self.record.wall[name] = self.record.wall.get(name, 0.0) + time.perf_counter() - t0
            self.wall_total[name] = self.wall_total.get(name, 0.0) + self.record.wall.get(name, 0.0)
        self.overhead_total += self.record.overhead
        self.previous = {n: dict(v) for n, v in self.published.items()}
        self.k += 1
        return self.record

    def _implicit_window(self) -> None:
        cfg = self.scenario.coupling
        saved = {n: copy.deepcopy(self.components[n].get_state()) for n in self.plan.step_order}
        last = None
        residual = math.inf
        for it in range(cfg.max_iterations):
            if it > 0:
                for n in self.plan.step_order:
                    self.components[n].set_state(copy.deepcopy(saved[n]))
            self._sweep(it)
            now = [np.asarray(v, float).copy() for _, v in self._exchanged()]
            if last is not None:
                residual = max((_relative_change(a, b) for a, b in zip(now, last)), default=0.0)
                if residual < cfg.tolerance:
                    break
            last = now
        self.record.iterations = it + 1
        self.record.residual = residual if math.isfinite(residual) else 0.0

    # -- run -----------------------------------------------------------------------------------------
    def run(self, until: int | None = None) -> None:
        """Step windows up to ``until`` (default: the end), notifying observers.

        A stop request (``stop_signal``) ends the run at the next window boundary with
        :class:`Interrupted`, after every observer's ``on_interrupt`` (the checkpoint); a component's
        :class:`EndOfSimulation` ends it as completed. Components are terminated when the run ends in
        any way (a return at ``until`` short of the end leaves them running).
        """
        until = self.n_windows if until is None else until
        completed = False
        try:
            self._notify("start")
            self.compile_kernels()
            if self.k == 0:
                self._notify("on_frame", 0)
            while self.k < until and self.ended is None:
                self._stop_if_asked()
                try:
                    self.step_window()
                except EndOfSimulation:
                    break
                self._notify_window()
                self._stop_if_asked()
            completed = self.k >= self.n_windows or self.ended is not None
            self.publish_all()  # a run that returns (until, or ended by a component) leaves every port
        except BaseException:
            self._finish(False)
            self.close()
            raise
        self._finish(completed)
        if completed:
            self.close(strict=True)

    def _notify_window(self) -> None:
        self._notify("on_window")
        if self.k % self.frame_windows == 0 or self.k == self.n_windows:
            self._notify("on_frame", self.frame if self.k % self.frame_windows == 0 else self.frame + 1)

    def _notify(self, event: str, *args) -> None:
        """Call ``event`` on every observer; an output library's failure to write becomes one clear error."""
        for obs in self.observers:
            try:
                getattr(obs, event)(self, *args)
            except RuntimeError as exc:  # netCDF4 reports a failed write (a full disk) as RuntimeError
                raise SimulationError(
                    f"cannot write {guard.open_files(obs)} at window {self.k}: {exc}; every "
                    f"frame and checkpoint before it is kept"
                ) from exc

    def _stop_if_asked(self) -> None:
        if self.stop_signal is not None:
            self.publish_all()  # the checkpoint keeps what the window published
            self._notify("on_interrupt")
            raise Interrupted(self.stop_signal)

    def _finish(self, completed: bool) -> None:
        errors = []
        for obs in self.observers:
            try:
                obs.finish(self, completed)
            except Exception as exc:  # every observer closes its files, even when one fails
                errors.append(exc)
        if errors and completed:
            raise errors[0]

    def close(self, strict: bool = False) -> None:
        """Terminate every component once (an FMU removes its extraction directory)."""
        if self._closed:
            return
        self._closed = True
        self._pre.abort()
        failures = []
        for name, comp in self.components.items():
            try:
                comp.terminate()
            except Exception as exc:
                failures.append(f"{name}: {type(exc).__name__}: {exc}")
        if failures and strict:
            raise SimulationError(f"terminate failed: {'; '.join(failures)}")

    # -- checkpoints ---------------------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        return {
            "k": self.k,
            "components": {n: copy.deepcopy(c.get_state()) for n, c in self.components.items()},
            "published": _dynamic_only(self.published, self.plan),
            "previous": _dynamic_only(self.previous, self.plan),
            "wall_total": dict(self.wall_total),
            "overhead_total": self.overhead_total,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        self.k = state["k"]
        for n, s in state["components"].items():
            if n in self.components:
                self.components[n].set_state(copy.deepcopy(s))
        for which in ("published", "previous"):
            target = getattr(self, which)
            for n, outs in state[which].items():
                target.setdefault(n, {}).update(outs)
        self.wall_total = dict(state["wall_total"])
        self.overhead_total = state["overhead_total"]


def _dynamic_only(values: dict[str, dict[str, Any]], plan: Plan) -> dict[str, dict[str, Any]]:
    out = {}
    for n, outs in values.items():
        node = plan.nodes[n]
        out[n] = {p.name: outs[p.name] for p in node.outputs if p.kind is not DataKind.GEOMETRY and p.name in outs}
    return out


def _relative_change(a: np.ndarray, b: np.ndarray) -> float:
    if a.shape != b.shape:
        return math.inf
    scale = max(float(np.max(np.abs(a), initial=0.0)), 1e-300)
    return float(np.max(np.abs(a - b), initial=0.0)) / scale
