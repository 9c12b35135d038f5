"""The rerun observer: a ``run.rrd`` in the run directory, optionally a live viewer.

Timelines ``step`` (window index) and ``sim_time`` (seconds). Entities per component:
``/<component>/<port>`` for recorded outputs (points, voxel clouds, scalars), ``/<component>/mesh``
for geometry that offers a mesh, ``/timing/<component>`` for the wall time of each window and
``/diagnostics/<component>/<key>`` for the component's diagnostics.
An explicit RecordingStream (never the global one) keeps tests and sweeps apart (NOTES.md). Its recording
id is the run directory's (``kegon-run.json``): the frames of a resumed run, written to
``run-resumed-<window>.rrd``, belong to the same recording, and the viewer shows one timeline.
"""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np

from .core import DataKind
from .output import selected
from .scheduler import Observer, Simulation

CLASS_COLORS = [(40, 90, 220), (120, 200, 255), (255, 255, 255), (255, 160, 40), (200, 60, 60)]


def _value_colors(values: np.ndarray, vmax: float) -> np.ndarray:
    """Packed RGBA u32 from white (dense) to pale blue (thin): one u32 per point is cheapest to log."""
    s = np.clip(values / vmax, 0.0, 1.0) if vmax > 0 else np.zeros_like(values)
    r = (150 + 105 * s).astype(np.uint32)
    g = (180 + 75 * s).astype(np.uint32)
    b = np.full_like(r, 255)
    return (r << 24) | (g << 16) | (b << 8) | np.uint32(255)


class RerunLogger(Observer):
    def __init__(self, run_dir: Path, record: list[str], spawn_viewer: bool = False,
                 volume_threshold: float = 1e-3, max_voxels: int = 100_000, filename: str = "run.rrd",
                 recording_id: str | None = None):
        self.path = Path(run_dir) / filename
        self.recording_id = recording_id or str(uuid.uuid4())  # a resumed run passes its run's id
        self.record = record
        self.spawn_viewer = spawn_viewer
        self.volume_threshold = volume_threshold
        self.max_voxels = max_voxels
        self.rec = None

    def start(self, sim: Simulation) -> None:
        import rerun as rr

        self.rr = rr
        self.rec = rr.RecordingStream("kegon", recording_id=self.recording_id)
        sinks = [rr.FileSink(str(self.path))]
        if self.spawn_viewer:
            self.rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        self.rec.set_sinks(*sinks, default_blueprint=self._blueprint(sim))
        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log("/", rr.AnnotationContext([
            rr.AnnotationInfo(id=i, label=label, color=CLASS_COLORS[i])
            for i, label in enumerate(("main", "free surface", "isolated"))]), static=True)
        for name in sim.plan.step_order:
            for port in sim.plan.nodes[name].outputs:
                value = sim.published[name].get(port.name)
                if port.kind is DataKind.GEOMETRY and hasattr(value, "mesh"):
                    vertices, triangles = value.mesh()
                    self.rec.log(f"/{name}/mesh", rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles,
                                                           albedo_factor=(110, 100, 90, 255)), static=True)

    def _blueprint(self, sim: Simulation):
        """A large 3-D view of the scene beside the per-window timings and each component's scalars."""
        import rerun.blueprint as rrb
        spatial = [n for n in sim.plan.step_order
                   if any(p.view in ("points", "volume") or p.kind is DataKind.GEOMETRY
                          for p in sim.plan.nodes[n].outputs)]
        scalar = [n for n in sim.plan.step_order if n not in spatial]
        plots = [rrb.TimeSeriesView(origin="/timing", name="wall time per window [s]")]
        plots += [rrb.TimeSeriesView(origin=f"/{n}", name=n) for n in scalar]
        views = [rrb.Spatial3DView(origin="/", contents=[f"/{n}/**" for n in spatial], name="scene"),
                 rrb.Vertical(*plots)] if spatial else [rrb.Vertical(*plots)]
        return rrb.Blueprint(rrb.Horizontal(*views, column_shares=[3, 2] if spatial else None),
                             collapse_panels=False)

    def _time(self, sim: Simulation) -> None:
        self.rec.set_time("step", sequence=sim.k)
        self.rec.set_time("sim_time", duration=sim.t)

    def on_window(self, sim: Simulation) -> None:
        rr = self.rr
        self._time(sim)
        for name, wall in sim.record.wall.items():
            self.rec.log(f"/timing/{name}", rr.Scalars(wall))
        for name, diags in sim.record.diagnostics.items():
            for key, val in diags.items():
                if np.isscalar(val) and np.isfinite(val):
                    self.rec.log(f"/diagnostics/{name}/{key}", rr.Scalars(float(val)))
        if sim.scheme == "implicit":
            self.rec.log("/coupling/iterations", rr.Scalars(sim.record.iterations))
            self.rec.log("/coupling/residual", rr.Scalars(sim.record.residual))

    def on_frame(self, sim: Simulation, frame: int) -> None:
        rr = self.rr
        self._time(sim)
        from .output import component_grid

        for name in sim.plan.step_order:
            outs = sim.published[name]
            for port in sim.plan.nodes[name].outputs:
                if not selected(self.record, name, port.name) or port.kind is DataKind.GEOMETRY:
                    continue
                value = outs.get(port.name)
                if port.view == "points" and value is not None and np.ndim(value) == 2:
                    kwargs = {}
                    if port.color_by and port.color_by in outs:
                        kwargs["class_ids"] = np.asarray(outs[port.color_by]).astype(np.uint16)
                    self.rec.log(f"/{name}/{port.name}", rr.Points3D(np.asarray(value, np.float32),
                                                                  radii=0.3, **kwargs))
                elif port.view == "volume" and value is not None:
                    grid = component_grid(sim, name)
                    if grid is not None:
                        self._log_volume(f"/{name}/{port.name}", np.asarray(value), grid)
                elif port.kind is DataKind.SCALAR and value is not None and np.ndim(value) == 0:
                    self.rec.log(f"/{name}/{port.name}", rr.Scalars(float(value)))

    def _log_volume(self, entity: str, value: np.ndarray, grid) -> None:
        vmax = float(value.max(initial=0.0))
        idx = np.argwhere(value > max(self.volume_threshold * vmax, 0.0)) if vmax > 0 else np.zeros((0, 3), int)
        if len(idx) > self.max_voxels:  # keep the densest voxels
            vals = value[tuple(idx.T)]
            idx = idx[np.argsort(vals)[-self.max_voxels:]]
        centers = np.asarray(grid.lo) + (idx + 0.5) * np.asarray(grid.spacing)
        vals = value[tuple(idx.T)]
        self.rec.log(entity, self.rr.Points3D(centers.astype(np.float32), radii=0.5 * min(grid.spacing),
                                              colors=_value_colors(vals, vmax)))

    def finish(self, sim: Simulation, completed: bool) -> None:
        if self.rec is not None:
            self.rec.flush()
            self.rec.disconnect()
            self.rec = None
