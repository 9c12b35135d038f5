"""A reusable conformance check of the component contract, for every component's tests.

    from kegon.framework.testing import check_component
    comp, outs = check_component(MyComponent, params={...}, inputs={...}, static_inputs={...})

It asserts that
- declared ports are well formed (known data kind, readable units, dims that match the data kind);
- every declared output is produced after setup and after each window, with the declared dtype, number
  of dimensions, size-3 ``xyz`` axes, one ``particle`` length per particle group, and read-only arrays;
- ``get_state()`` is plain data (:mod:`kegon.framework.statedata`: arrays, numbers, strings, bytes in
  dicts, lists and tuples) and comes back bit-identical through the checkpoint format (JSON + ``.npz``,
  no pickles);
- ``set_state`` of that round-tripped state followed by a window is bit-identical to the window without
  it, on the same instance and on a fresh instance set up the same way (this catches state a component
  forgot).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from . import statedata
from .core import Component, Context, DataKind, Port
from .scheduler import substep_count
from .units import is_known

InputsLike = Mapping[str, Any] | Callable[[int, float], Mapping[str, Any]]


def check_ports(cls: type[Component], params) -> None:
    inputs, outputs = cls.ports(params)
    for port in (*inputs, *outputs):
        assert isinstance(port, Port), f"{cls.__name__}: {port!r} is not a Port"
        assert is_known(port.units), f"{cls.__name__}.{port.name}: unknown units {port.units!r}"
        if port.kind is DataKind.GRID_FIELD:
            assert port.dims[:3] == ("x", "y", "z"), f"{port.name}: grid fields have dims x, y, z first"
        if port.kind is DataKind.PARTICLES:
            assert port.dims[:1] == ("particle",), f"{port.name}: particle arrays have dim 'particle' first"
            assert port.group, f"{port.name}: particle ports name their group"
        if port.labels:
            assert port.dims, f"{port.name}: labels name the entries of the last dimension; declare dims"
    names = [p.name for p in outputs]
    assert len(names) == len(set(names)), f"{cls.__name__}: duplicate output names {names}"


def check_outputs(cls: type[Component], params, outputs: Mapping[str, Any]) -> None:
    """Assert that ``outputs`` matches the declared output ports."""
    _, declared = cls.ports(params)
    group_len: dict[str | None, int] = {}
    for port in declared:
        assert port.name in outputs, f"{cls.__name__}: declared output {port.name!r} was not produced"
        value = outputs[port.name]
        if port.kind is DataKind.GEOMETRY:
            assert value is not None, f"{port.name}: geometry output is None"
            continue
        assert isinstance(value, np.ndarray), f"{port.name}: expected an ndarray, got {type(value)}"
        assert value.dtype == np.dtype(port.dtype), f"{port.name}: dtype {value.dtype}, declared {port.dtype}"
        assert not value.flags.writeable, f"{port.name}: published arrays must be read-only"
        if port.labels:
            assert value.ndim and value.shape[-1] == len(port.labels), (
                f"{port.name}: {len(port.labels)} labels for a last axis of {value.shape[-1:]}"
            )
        if port.kind is DataKind.SCALAR:
            assert value.ndim <= 1, f"{port.name}: a scalar port carries a 0-d (or short 1-d) array"
            assert value.ndim == 0 or len(port.dims) in (0, 1), f"{port.name}: dims {port.dims} for {value.shape}"
            continue
        assert value.ndim == len(port.dims), f"{port.name}: ndim {value.ndim}, declared dims {port.dims}"
        for axis, dim in enumerate(port.dims):
            if dim == "xyz":
                assert value.shape[axis] == 3, f"{port.name}: axis {axis} ('xyz') has size {value.shape[axis]}"
        if port.kind is DataKind.PARTICLES:
            n = group_len.setdefault(port.group, value.shape[0])
            assert value.shape[0] == n, f"{port.name}: {value.shape[0]} particles, group {port.group} has {n}"
    extra = set(outputs) - {p.name for p in declared}
    assert not extra, f"{cls.__name__}: undeclared outputs {sorted(extra)}"


def _inputs_at(inputs: InputsLike | None, k: int, t: float) -> Mapping[str, Any]:
    if inputs is None:
        return {}
    return inputs(k, t) if callable(inputs) else inputs


def _make(cls, params, static_inputs, window, seed, name) -> Component:
    comp = cls(params, name)
    ctx = Context(
        name=name,
        rng=np.random.default_rng(seed),
        window=window,
        t_start=0.0,
        t_end=100 * window,
        inputs=dict(static_inputs or {}),
    )
    comp.setup(ctx)
    return comp


def step_window(comp: Component, t: float, window: float) -> int:
    """One coupling window: substeps from ``max_dt`` exactly as the scheduler takes them."""
    n = substep_count(window, comp.max_dt())
    for j in range(n):
        comp.do_step(t + j * window / n, window / n)
    return n


def checkpointed_state(comp: Component) -> Any:
    """``comp.get_state()`` through the checkpoint format, asserted to be plain data that survives it."""
    state = comp.get_state()
    try:
        back = statedata.roundtrip(state)
    except statedata.NotData as exc:
        raise AssertionError(f"{type(comp).__name__}.get_state() is not plain data: {exc}") from None
    diff = statedata.difference(state, back)
    assert diff is None, f"{type(comp).__name__}.get_state() changes through the checkpoint format: {diff}"
    return back


def _assert_same(a: Mapping[str, Any], b: Mapping[str, Any], what: str) -> None:
    for key, va in a.items():
        vb = b[key]
        if isinstance(va, np.ndarray):
            assert va.shape == vb.shape and va.dtype == vb.dtype, f"{what}: {key} shape/dtype differ"
            assert np.array_equal(va, vb, equal_nan=True), f"{what}: output {key!r} differs after set_state"


def check_component(
    cls: type[Component],
    params: Mapping[str, Any] | Any = None,
    *,
    inputs: InputsLike | None = None,
    static_inputs: Mapping[str, Any] | None = None,
    window: float = 0.01,
    warmup: int = 2,
    seed: int = 0,
):
    """Run the conformance check; returns (component after the check, its last outputs)."""
    if params is None or isinstance(params, Mapping):
        params = cls.Parameters(**(params or {}))
    check_ports(cls, params)
    a = _make(cls, params, static_inputs, window, seed, "under-test")
    check_outputs(cls, params, a.get_outputs())
    t = 0.0
    for k in range(warmup):
        a.set_inputs(_inputs_at(inputs, k, t))
        step_window(a, t, window)
        check_outputs(cls, params, a.get_outputs())
        t = (k + 1) * window

    k = warmup
    state = checkpointed_state(a)
    a.set_inputs(_inputs_at(inputs, k, t))
    step_window(a, t, window)
    reference = a.get_outputs()
    check_outputs(cls, params, reference)

    a.set_state(statedata.roundtrip(state))
    a.set_inputs(_inputs_at(inputs, k, t))
    step_window(a, t, window)
    _assert_same(reference, a.get_outputs(), "same instance")

    b = _make(cls, params, static_inputs, window, seed + 12345, "under-test")
    for j in range(warmup):  # give b the same history of inputs so that input caches match
        b.set_inputs(_inputs_at(inputs, j, j * window))
    b.set_state(statedata.roundtrip(state))
    b.set_inputs(_inputs_at(inputs, k, t))
    step_window(b, t, window)
    _assert_same(reference, b.get_outputs(), "fresh instance")
    a.terminate()
    b.terminate()
    return a, reference


def loaded_kernels(*modules) -> dict[str, int]:
    """{kernel name: compiled or cache-loaded signatures in this process} for the numba dispatchers
    (and threaded kernels) of ``modules``: a component's ``compile()`` covers its run when stepping adds none.
    Empty with ``NUMBA_DISABLE_JIT``: the kernels are plain functions."""
    out: dict[str, int] = {}
    for module in modules:
        for name, obj in vars(module).items():
            disp = getattr(obj, "build", obj)  # a numerics.Threaded holds its compiled function
            if hasattr(disp, "overloads"):
                out[f"{module.__name__}.{name}"] = len(disp.overloads)
    return out
