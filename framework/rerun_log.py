"""The rerun observer: a ``run.rrd`` in the run directory, optionally a live viewer.

Timelines ``step`` (window index) and ``sim_time`` (seconds). Entities per component:

- ``/<component>/<port>``: recorded outputs: points (``view: points``), a volume (``view: volume``:
  ``rr.Volume3D`` on the field's grid, its colour scale logarithmic over the port's
  ``Display.value_range``; values below the range are not drawn), scalars (one series each, or one per
  label along a small last dimension);
- ``/<component>/mesh``: geometry that offers a mesh;
- ``/timing/<component>``: the wall time of each window [s], without kernel compilation (which the
  scheduler times apart: see :meth:`Component.compile`);
- ``/diagnostics/<component>/<key>``: the component's per-window diagnostics;
- ``/notes``: text log entries: the plan's notes, the compile phase, kernels compiled mid-run, how the
  run ended.

The default blueprint: the scene in 3-D seen from the side (looking along +y, x to the right, z up, as
``kegon render``'s side view), beside one time-series plot per unit (values of one unit share an
axis, never values of different units), and tabs with the timings, each component's diagnostics and
the notes.

An explicit RecordingStream (never the global one) keeps tests and sweeps apart (NOTES.md). Its recording
id is the run directory's (``kegon-run.json``), so every run, and every variant of a sweep, is its own
recording and is named after its directory in the viewer; the frames of a resumed run, written to
``run-resumed-<window>.rrd``, belong to the same recording, and the viewer shows one timeline.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from .core import DataKind, Display, Grid, Port
from .output import compile_line, component_grid, midrun_lines, selected
from .scheduler import Observer, Simulation

if TYPE_CHECKING:
    from rerun import RecordingStream

PALETTE = [(74, 144, 226), (232, 244, 255), (255, 160, 40), (120, 200, 120), (200, 90, 200), (230, 80, 80)]
CLASS_COLORS = [(40, 90, 220), (120, 200, 255), (255, 255, 255), (255, 160, 40), (200, 60, 60), (120, 200, 120)]
POINT_RADIUS = -1.5  # where a port's Display gives no radius [m]: 1.5 screen points (rerun: negative = ui points)
MAX_LABELLED = 16  # a scalar port with at most this many entries along its last dimension: one series each


def _display(port: Port) -> Display:
    return port.display or Display()


def label_of(port: Port) -> str:
    return _display(port).label or port.name


def _scalar_labels(port: Port) -> list[str] | None:
    """Series names of a 1-d scalar port (its labels, or x, y, z), None for a 0-d one."""
    if not port.dims:
        return None
    if port.labels:
        return [f"{label_of(port)} {lab}" for lab in port.labels]
    if port.dims[-1] == "xyz":
        return [f"{label_of(port)} {c}" for c in "xyz"]
    return None


def scalar_ports(sim: Simulation, record: list[str]) -> list[tuple[str, Port]]:
    """The recorded scalar outputs that are plotted: 0-d, or 1-d with labelled entries."""
    out = []
    for name in sim.plan.step_order:
        for port in sim.plan.nodes[name].outputs:
            if (
                port.kind is DataKind.SCALAR
                and selected(record, name, port.name)
                and (not port.dims or (len(port.dims) == 1 and _scalar_labels(port)))
            ):
                out.append((name, port))
    return out


def plot_groups(sim: Simulation, record: list[str]) -> list[tuple[str, list[str]]]:
    """(title, entity paths) of the time-series plots: one per unit, so that an axis has one unit."""
    by_unit: dict[str, list[tuple[str, Port]]] = {}
    for name, port in scalar_ports(sim, record):
        by_unit.setdefault(port.units, []).append((name, port))
    groups = []
    for units, members in by_unit.items():
        comps = sorted({n for n, _ in members})
        title = f"{', '.join(comps) if len(comps) <= 2 else 'scalars'} [{units}]"
        groups.append((title, [f"/{n}/{p.name}" for n, p in members]))
    return groups


def scene_bounds(sim: Simulation) -> tuple[np.ndarray, np.ndarray] | None:
    """(lo, hi) [m] of the scene: a geometry output's box, else a grid's."""
    for name in sim.plan.setup_order:
        for value in sim.published.get(name, {}).values():
            lo, hi = getattr(value, "lo", None), getattr(value, "hi", None)
            if lo is not None and hi is not None and np.size(lo) == 3 and not isinstance(value, Grid):
                return np.asarray(lo, float), np.asarray(hi, float)
    for name in sim.plan.step_order:
        grid = component_grid(sim, name)
        if grid is not None:
            return np.asarray(grid.lo, float), np.asarray(grid.hi, float)
    return None


def side_camera(bounds) -> tuple[list[float], list[float]] | None:
    """(eye position, look target) [m]: from low y towards +y, far enough to see the whole x-z extent."""
    if bounds is None:
        return None
    lo, hi = bounds
    centre = 0.5 * (lo + hi)
    size = hi - lo
    distance = 0.5 * size[1] + 1.25 * max(size[0], size[2])
    eye = centre + np.array([0.0, -distance, 0.1 * size[2]])
    return eye.tolist(), centre.tolist()


def _volume_values(value: np.ndarray, vrange: tuple[float, float], log: bool) -> tuple[np.ndarray, list[float]]:
    """The field as Volume3D wants it: float16, dims (z, y, x); log10 on a log scale (f16 ends at 65504).
    Values below the range are set below it, so that they are not drawn."""
    lo, hi = vrange
    v = np.asarray(value, np.float64)
    if log:
        shown = np.where(v >= lo, np.log10(np.maximum(v, lo)), np.log10(lo) - 1.0)
        rng = [float(np.log10(lo)), float(np.log10(hi))]
    else:
        shown = np.where(v >= lo, v, lo - (hi - lo))
        rng = [lo, hi]
    return np.ascontiguousarray(shown.transpose(2, 1, 0)).astype(np.float16), rng


class RerunLogger(Observer):
    def __init__(
        self,
        run_dir: Path,
        record: list[str],
        spawn_viewer: bool = False,
        filename: str = "run.rrd",
        recording_id: str | None = None,
        name: str | None = None,
    ):
        self.path = Path(run_dir) / filename
        self.recording_id = recording_id or str(uuid.uuid4())  # a resumed run passes its run's id
        self.name = name or Path(run_dir).name  # shown in the viewer
        self.record = record
        self.spawn_viewer = spawn_viewer
        self.ranges: dict[str, tuple[float, float]] = {}  # volume entity -> its fixed colour scale
        self._rec: RecordingStream | None = None  # from start() to finish()

    @property
    def rec(self) -> RecordingStream:
        """The recording, for the methods the scheduler calls between start() and finish()."""
        if self._rec is None:
            raise RuntimeError(f"{self.path}: the rerun logger is used outside start() ... finish()")
        return self._rec

    def start(self, sim: Simulation) -> None:
        import rerun as rr

        self.rr = rr
        self._rec = rr.RecordingStream("kegon", recording_id=self.recording_id)
        sinks: list[Any] = [rr.FileSink(str(self.path))]  # rerun's LogSinkLike
        if self.spawn_viewer:
            self.rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        self.rec.set_sinks(*sinks, default_blueprint=self._blueprint(sim))
        self.rec.send_recording_name(self.name)
        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_static(sim)
        self._time(sim)
        for note in sim.plan.notes:
            self.note(note, "INFO")

    def _log_static(self, sim: Simulation) -> None:
        rr = self.rr
        for name in sim.plan.step_order:
            outs = sim.plan.nodes[name].outputs
            for port in outs:
                value = sim.published[name].get(port.name)
                if port.kind is DataKind.GEOMETRY and value is not None and hasattr(value, "mesh"):
                    vertices, triangles = value.mesh()
                    self.rec.log(
                        f"/{name}/mesh",
                        rr.Mesh3D(
                            vertex_positions=vertices, triangle_indices=triangles, albedo_factor=(110, 100, 90, 255)
                        ),
                        static=True,
                    )
                elif port.view == "points" and port.color_by:
                    classes = next((p for p in outs if p.name == port.color_by), None)
                    self._log_classes(f"/{name}/{port.name}", classes)
        for name, port in scalar_ports(sim, self.record):
            names = _scalar_labels(port) or [label_of(port)]
            self.rec.log(f"/{name}/{port.name}", rr.SeriesLines(names=names), static=True)

    def _log_classes(self, entity: str, classes: Port | None) -> None:
        """The class labels and colours of a colour-by port (its CF flag_values and flag_meanings)."""
        if classes is None or "flag_values" not in classes.attrs:
            return
        ids = [int(v) for v in classes.attrs["flag_values"]]
        labels = str(classes.attrs.get("flag_meanings", "")).split()
        self.rec.log(
            entity,
            self.rr.AnnotationContext(
                [
                    self.rr.AnnotationInfo(id=i, label=lab.replace("_", " "), color=CLASS_COLORS[j % len(CLASS_COLORS)])
                    for j, (i, lab) in enumerate(zip(ids, labels))
                ]
            ),
            static=True,
        )

    def _blueprint(self, sim: Simulation):
        """The scene seen from the side, one plot per unit, tabs of timings, diagnostics and notes."""
        import rerun.blueprint as rrb

        spatial = [
            n
            for n in sim.plan.step_order
            if any(p.view in ("points", "volume") or p.kind is DataKind.GEOMETRY for p in sim.plan.nodes[n].outputs)
        ]
        plots = [
            rrb.TimeSeriesView(origin="/", contents=paths, name=title) for title, paths in plot_groups(sim, self.record)
        ]
        tabs: list[rrb.View] = [rrb.TimeSeriesView(origin="/timing", name="wall time per window [s]")]
        tabs += [rrb.TimeSeriesView(origin=f"/diagnostics/{n}", name=f"{n} diagnostics") for n in sim.plan.step_order]
        if sim.scheme == "implicit":
            tabs.append(rrb.TimeSeriesView(origin="/coupling", name="coupling iterations, residual"))
        tabs.append(rrb.TextLogView(origin="/notes", name="notes"))
        side = (
            rrb.Vertical(rrb.Grid(*plots, grid_columns=2), rrb.Tabs(*tabs), row_shares=[3, 2])
            if plots
            else rrb.Tabs(*tabs)
        )
        time = rrb.TimePanel(timeline="sim_time", play_state="following", state="collapsed")  # at the last frame
        if not spatial:
            return rrb.Blueprint(side, time, collapse_panels=True)
        camera = side_camera(scene_bounds(sim))
        eye = rrb.EyeControls3D(position=camera[0], look_target=camera[1], eye_up=[0, 0, 1]) if camera else None
        scene = rrb.Spatial3DView(
            origin="/",
            contents=[f"/{n}/**" for n in spatial],
            name="scene (side view)",
            eye_controls=eye,
            background=[18, 26, 36],
        )
        return rrb.Blueprint(rrb.Horizontal(scene, side, column_shares=[3, 2]), time, collapse_panels=True)

    def _time(self, sim: Simulation) -> None:
        self.rec.set_time("step", sequence=sim.k)
        self.rec.set_time("sim_time", duration=sim.t)

    def note(self, text: str, level: str = "INFO") -> None:
        if self._rec is not None:
            self._rec.log("/notes", self.rr.TextLog(text, level=level))

    def on_compiled(self, sim: Simulation) -> None:
        self._time(sim)
        self.note(f"{compile_line(sim)}; not in the timings")

    def on_window(self, sim: Simulation) -> None:
        rr = self.rr
        self._time(sim)
        for name, wall in sim.record.wall.items():
            self.rec.log(f"/timing/{name}", rr.Scalars(wall))
        for name, diags in sim.record.diagnostics.items():
            for key, val in diags.items():
                if np.isscalar(val) and np.isfinite(val):
                    # a float (the type np.isscalar narrows it to leaves float out)
                    self.rec.log(f"/diagnostics/{name}/{key}", rr.Scalars(float(cast(float, val))))
        if sim.scheme == "implicit":
            self.rec.log("/coupling/iterations", rr.Scalars(sim.record.iterations))
            self.rec.log("/coupling/residual", rr.Scalars(sim.record.residual))
        for line in midrun_lines([(sim.record.k, n, c) for n, c in sim.record.compiled]):
            self.note(line, "WARN")

    def on_frame(self, sim: Simulation, frame: int) -> None:
        self._time(sim)
        for name in sim.plan.step_order:
            outs = sim.published[name]
            for i, port in enumerate(sim.plan.nodes[name].outputs):
                if not selected(self.record, name, port.name) or port.kind is DataKind.GEOMETRY:
                    continue
                value = outs.get(port.name)
                if value is None:
                    continue
                entity = f"/{name}/{port.name}"
                if port.view == "points" and np.ndim(value) == 2:
                    self._log_points(entity, port, value, outs, i)
                elif port.view == "volume":
                    grid = component_grid(sim, name)
                    if grid is not None:
                        self._log_volume(entity, port, np.asarray(value), grid)
                elif port.kind is DataKind.SCALAR and (np.ndim(value) == 0 or _scalar_labels(port)):
                    self.rec.log(entity, self.rr.Scalars(np.asarray(value, float).ravel()))

    def _log_points(self, entity: str, port: Port, value, outs, index: int) -> None:
        d = _display(port)
        kwargs: dict[str, Any] = {}
        if port.color_by and port.color_by in outs:
            kwargs["class_ids"] = np.asarray(outs[port.color_by]).astype(np.uint16)
        else:
            kwargs["colors"] = d.color or PALETTE[index % len(PALETTE)]
            if d.opacity is not None:  # rerun takes (r, g, b, a)
                kwargs["colors"] = (*kwargs["colors"][:3], round(255 * d.opacity))
        self.rec.log(entity, self.rr.Points3D(np.asarray(value, np.float32), radii=d.radius or POINT_RADIUS, **kwargs))

    def _log_volume(self, entity: str, port: Port, value: np.ndarray, grid: Grid) -> None:
        d = _display(port)
        vrange = d.value_range or self.ranges.get(entity)
        if vrange is None:  # no declared scale: fixed by the first frame that holds anything
            vmax = float(np.max(value, initial=0.0))
            if not vmax > 0:
                return
            vrange = (1e-3 * vmax, vmax)
        self.ranges[entity] = vrange
        values, rng = _volume_values(value, vrange, d.log is not False)
        self.rec.log(
            entity,
            self.rr.Volume3D(
                values,
                voxel_size=list(grid.spacing),
                translation=list(grid.lo),
                value_range=rng,
                colormap="grayscale",
                gamma=1.0,
                optical_density=4.0,
            ),
        )

    def on_interrupt(self, sim: Simulation) -> None:
        self._time(sim)
        self.note(f"stopped by a signal at window {sim.k}; the run can be resumed", "WARN")

    def finish(self, sim: Simulation, completed: bool) -> None:
        if self._rec is not None:
            self._time(sim)
            if sim.ended:
                self.note(sim.ended, "INFO")
            self.note(
                f"{'completed' if completed else 'ended'} at window {sim.k} of {sim.n_windows}",
                "INFO" if completed else "WARN",
            )
            self._rec.flush()
            self._rec.disconnect()
            self._rec = None
