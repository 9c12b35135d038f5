"""kegon render on a small coupled run, and what the rerun recording of that run holds."""

import numpy as np
from conftest import tiny_falls

from kegon.framework import api
from kegon.framework.render import render


def test_render_writes_side_and_front_views_and_rerun_holds_the_scene(tmp_path):
    data = tiny_falls(end=0.4, window=0.04, netcdf=True, rerun=True)
    res = api.run(data, out=tmp_path / "run", progress=False)
    paths = render(res.run_dir, [0.0, 0.4])
    assert len(paths) == 2 and all(p.stat().st_size > 10_000 for p in paths)
    import rerun as rr

    reader = rr.chunk.RrdReader(str(res.run_dir / "run.rrd"))
    static = {c.entity_path for c in reader.stream().filter(is_static=True)}
    assert "/terrain/mesh" in static
    timeful = {c.entity_path for c in reader.stream().filter(is_static=False)}
    assert {"/stream/water_position", "/cloud/cloud_density", "/timing/cloud", "/diagnostics/spray/present"} <= timeful
    water = res.snapshot("stream", "water", -1)
    assert water["water_position"].shape[1] == 3 and np.isfinite(water["water_position"]).all()
