"""The component graph: who feeds whom, checked before any compute.

Small pure functions over plain data (mosaik-style): ``connect`` wires inputs to outputs (explicit
``connections:`` first, then matching port names), ``check_edges`` checks data kinds, units and dtypes,
``required_components`` keeps only what the scene needs, ``setup_order`` orders the static (geometry)
edges and ``step_order`` the dynamic ones, breaking feedback loops only where an edge is lagged.
"""

from __future__ import annotations

import dataclasses
import fnmatch
from collections.abc import Mapping

import numpy as np

from .core import Component, DataKind, Parameters, Port, ScenarioError
from .units import conversion


@dataclasses.dataclass(frozen=True)
class Node:
    name: str
    kind: str
    impl: str
    cls: type[Component]
    params: Parameters
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]

    def output(self, name: str) -> Port | None:
        return next((p for p in self.outputs if p.name == name), None)

    def input(self, name: str) -> Port | None:
        return next((p for p in self.inputs if p.name == name), None)


@dataclasses.dataclass(frozen=True)
class Edge:
    src: str
    src_port: str
    dst: str
    dst_port: str
    kind: DataKind
    lag: bool = False
    initial: float | None = None
    scale: float = 1.0
    offset: float = 0.0
    dtype: str = "float64"  # the consumer's dtype

    @property
    def static(self) -> bool:
        return self.kind is DataKind.GEOMETRY

    def label(self) -> str:
        return f"{self.src}.{self.src_port} -> {self.dst}.{self.dst_port}"

    def convert(self, value):
        """The producer's value in the consumer's units and dtype (read-only)."""
        if self.static or not isinstance(value, np.ndarray):
            return value
        if self.scale == 1.0 and self.offset == 0.0 and value.dtype == np.dtype(self.dtype):
            return value
        out = value.astype(self.dtype, copy=True)
        if self.scale != 1.0:
            out *= self.scale
        if self.offset != 0.0:
            out += self.offset
        out.flags.writeable = False
        return out


@dataclasses.dataclass(frozen=True)
class Plan:
    nodes: dict[str, Node]  # the components that are built
    edges: tuple[Edge, ...]
    setup_order: tuple[str, ...]
    step_order: tuple[str, ...]
    skipped: tuple[str, ...]  # components nobody needs
    notes: tuple[str, ...]  # what the check decided (lagged edges, skips, conversions)

    def inputs_of(self, name: str) -> list[Edge]:
        return [e for e in self.edges if e.dst == name]

    def sources(self) -> list[str]:
        """Components fed by nothing dynamic: they can be computed once and replayed."""
        return [n for n in self.step_order if not any(not e.static for e in self.inputs_of(n))]


def connect(nodes: Mapping[str, Node], connections) -> tuple[list[Edge], list[str]]:
    """Wire every input: explicit connections first, then the unique output of the same name."""
    problems: list[str] = []
    edges: list[Edge] = []
    explicit = {}
    for i, c in enumerate(connections):
        src, _, sport = c.source.partition(".")
        dst, _, dport = c.to.partition(".")
        where = f"connections[{i}]"
        if src not in nodes or dst not in nodes:
            continue  # reported by scenario validation, or the end is a skipped component
        if nodes[src].output(sport) is None:
            problems.append(
                f"{where}.from: {src} has no output {sport!r}; outputs: "
                f"{', '.join(p.name for p in nodes[src].outputs) or 'none'}"
            )
            continue
        if nodes[dst].input(dport) is None:
            problems.append(
                f"{where}.to: {dst} has no input {dport!r}; inputs: "
                f"{', '.join(p.name for p in nodes[dst].inputs) or 'none'}"
            )
            continue
        explicit[(dst, dport)] = (src, sport, c.lag, c.initial)
    producers: dict[str, list[str]] = {}
    for name, node in nodes.items():
        for p in node.outputs:
            producers.setdefault(p.name, []).append(name)
    for name, node in nodes.items():
        for port in node.inputs:
            if (name, port.name) in explicit:
                src, sport, lag, initial = explicit[(name, port.name)]
            else:
                found = [n for n in producers.get(port.name, []) if n != name]
                if len(found) > 1:
                    problems.append(
                        f"{name}.{port.name}: provided by {', '.join(found)}; "
                        f"say which in connections: (from: {found[0]}.{port.name}, to: {name}.{port.name})"
                    )
                    continue
                if not found:
                    if port.required:
                        problems.append(
                            f"{name}.{port.name}: required input ({port.kind.value}, {port.units}) "
                            f"is not connected: no component provides {port.name!r}"
                        )
                    continue
                src, sport, lag, initial = found[0], port.name, None, None
            edge, problem = _edge(nodes[src], sport, node, port, lag, initial)
            if problem:
                problems.append(problem)
            elif edge is not None:  # _edge returns an edge or a problem
                edges.append(edge)
    return edges, problems


def _edge(src: Node, sport: str, dst: Node, port: Port, lag, initial) -> tuple[Edge | None, str | None]:
    out = src.output(sport)
    label = f"{src.name}.{sport} -> {dst.name}.{port.name}"
    if out is None:  # the callers pass only outputs they found on src
        return None, f"{label}: {src.name} has no output {sport!r}"
    if out.kind is not port.kind:
        return None, f"{label}: data kinds differ ({out.kind.value} -> {port.kind.value})"
    if out.dims != port.dims and out.kind not in (DataKind.GEOMETRY, DataKind.SCALAR):
        return None, f"{label}: dims differ ({out.dims} -> {port.dims})"
    conv = conversion(out.units, port.units)
    if conv is None:
        return None, f"{label}: units {out.units!r} cannot be converted to {port.units!r}"
    if out.kind is not DataKind.GEOMETRY:
        a, b = np.dtype(out.dtype), np.dtype(port.dtype)
        if a != b and not (a.kind == "f" and b.kind == "f"):
            return None, f"{label}: dtypes differ ({a} -> {b}); only float widths are converted"
        if conv != (1.0, 0.0) and b.kind != "f":
            return None, f"{label}: a unit conversion needs a float input, {port.name} is {b}"
    lag = port.lag if lag is None else lag
    initial = port.initial if initial is None else initial
    return Edge(src.name, sport, dst.name, port.name, out.kind, bool(lag), initial, conv[0], conv[1], port.dtype), None


def required_components(nodes: Mapping[str, Node], edges: list[Edge], record: list[str]) -> set[str]:
    """Components matched by ``record`` patterns, and everything that feeds them (transitively)."""
    roots = set()
    for pattern in record:
        comp = pattern.split(".", 1)[0]
        roots |= {n for n in nodes if fnmatch.fnmatchcase(n, comp)}
    needed, todo = set(), list(roots)
    while todo:
        n = todo.pop()
        if n in needed:
            continue
        needed.add(n)
        todo.extend(e.src for e in edges if e.dst == n)
    return needed


def topological(names: list[str], edges: list[tuple[str, str]]) -> tuple[list[str], list[str] | None]:
    """Kahn's order keeping the given order among ready nodes; returns (order, a cycle or None)."""
    indeg = {n: 0 for n in names}
    for _, b in edges:
        indeg[b] += 1
    order, ready = [], [n for n in names if indeg[n] == 0]
    while ready:
        n = ready.pop(0)
        order.append(n)
        for a, b in edges:
            if a == n:
                indeg[b] -= 1
                if indeg[b] == 0:
                    ready.append(b)
                    ready.sort(key=names.index)
    if len(order) == len(names):
        return order, None
    rest = [n for n in names if n not in order]
    return order, _find_cycle(rest, [(a, b) for a, b in edges if a in rest and b in rest])


def _find_cycle(names, edges) -> list[str]:
    succ = {n: [b for a, b in edges if a == n] for n in names}
    path: list[str] = []
    seen: set[str] = set()

    def dfs(n):
        if n in path:
            return path[path.index(n) :] + [n]
        if n in seen:
            return None
        seen.add(n)
        path.append(n)
        for m in succ[n]:
            found = dfs(m)
            if found:
                return found
        path.pop()
        return None

    for n in names:
        found = dfs(n)
        if found:
            return found
    return names


def build_plan(nodes: Mapping[str, Node], connections, record: list[str], order: list[str] | None, scheme: str) -> Plan:
    """Check the graph and decide what is built, in which order, and which edges are lagged."""
    edges, problems = connect(nodes, connections)
    if problems:
        raise ScenarioError(problems)
    needed = required_components(nodes, edges, record)
    names = [n for n in nodes if n in needed]
    skipped = tuple(n for n in nodes if n not in needed)
    edges = [e for e in edges if e.src in needed and e.dst in needed]
    notes = [f"not built: {n} (nothing consumes or records its outputs)" for n in skipped]
    kept = {n: nodes[n] for n in names}
    # setup follows the static edges
    static_pairs = sorted({(e.src, e.dst) for e in edges if e.static})
    setup, cycle = topological(names, static_pairs)
    if cycle:
        raise ScenarioError(f"geometry inputs form a loop: {' -> '.join(cycle)}; geometry must be static")
    # stepping follows the dynamic, non-lagged edges
    dynamic = [e for e in edges if not e.static]
    if order:
        missing = [n for n in names if n not in order]
        if missing:
            raise ScenarioError(
                f"coupling.order: {', '.join(missing)} missing; order must list every built "
                f"component: {', '.join(names)}"
            )
        step = [n for n in order if n in needed]
        lagged = []
        for i, e in enumerate(dynamic):
            if not e.lag and step.index(e.src) > step.index(e.dst):
                dynamic[i] = e = dataclasses.replace(e, lag=True)
                lagged.append(e)
        for e in lagged:
            notes.append(f"lagged by the order: {e.label()} reads the previous window (initial: {_initial_text(e)})")
    else:
        pairs = sorted({(e.src, e.dst) for e in dynamic if not e.lag})
        step, cycle = topological(names, pairs)
        if cycle:
            loop = " -> ".join(cycle)
            raise ScenarioError(
                f"feedback loop without a lagged edge: {loop}. Break it: add to connections: "
                f"(from: {cycle[-2]}.<port>, to: {cycle[-1]}.<port>, lag: true, initial: 0.0), "
                f"or give coupling.order"
            )
    for e in dynamic:
        if e.lag and not any(
            note.endswith(f"{e.label()} reads the previous window (initial: {_initial_text(e)})") for note in notes
        ):
            notes.append(f"lagged edge: {e.label()} reads the previous window (initial: {_initial_text(e)})")
        if (e.scale, e.offset) != (1.0, 0.0):
            out, inp = nodes[e.src].output(e.src_port), nodes[e.dst].input(e.dst_port)
            if out is None or inp is None:  # an edge is made only between existing ports
                raise ValueError(f"edge {e.label()}: a port it names is not on its component")
            notes.append(f"converted: {e.label()} ({out.units} -> {inp.units})")
    if scheme == "jacobi":
        notes.append("jacobi: every component reads the values of the previous window")
    all_edges = tuple(dynamic) + tuple(e for e in edges if e.static)
    return Plan(kept, all_edges, tuple(setup), tuple(step), skipped, tuple(notes))


def _initial_text(e: Edge) -> str:
    return f"{e.initial:g}" if e.initial is not None else f"{e.src}'s output after setup"
