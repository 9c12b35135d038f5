"""The paper's question on a coarse sweep: how the rock's height shapes the cloud (what kegon shows).

Rock heights 20 and 60 m in front of the default scene's fall, at a coarse resolution (32 x 22 x 26
voxels of about 7.5 m, 1 m parcels, 50 ms windows, 10 s), the variants sharing one seed. (At 10 m
voxels, 24 x 16 x 20, no visible cloud crossed either crest in 15 s: measured.) kegon shows the
paper's 'a lower rock makes the cloud spread more over the rock': the spray wind carries visible cloud
over the 20 m rock's crest, and none over the 60 m rock's (below one visible voxel's worth, which is
zero). The soaring height along the face does not grow with the rock (the cloud stays in the pool
behind a high rock), so no trend is asserted for it; see the README.
"""

import csv

import pytest
import yaml

from kegon.framework import api
from kegon.framework.sweep import sweep


@pytest.mark.parametrize("model", ["balanced", "paper"])
def test_a_lower_rock_lets_the_cloud_over_its_crest(model, tmp_path):
    data = api.load(None).resolved()
    data["time"] = {"start": 0.0, "end": 10.0, "window": 0.05}
    data["output"].update({"every": 10.0, "rerun": False, "record": ["measures"]})
    data["components"]["cloud"]["params"]["grid"] = [32, 22, 26]
    data["components"]["stream"]["params"]["spacing"] = 1.0
    data["components"]["spray"]["params"].update({"splash_droplet_mass": 2.0, "mist_droplet_mass": 0.2})
    data["components"]["atmosphere"]["params"]["buoyancy_model"] = model
    data["sweep"] = {"parameters": {"components.terrain.params.rock.height": [20.0, 60.0]}}
    path = tmp_path / "trend.yaml"
    path.write_text(yaml.safe_dump(data))
    out = sweep(path, out=tmp_path / "sweep", workers=2, progress=False)
    with open(out / "measures.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["completed"] * 2
    one_voxel = 500.0 * 240 * 160 * 200 / (32 * 22 * 26)  # visible_density x the voxel volume [m3]
    over = [float(r["measures.crest_transport"]) for r in rows]
    assert over[0] > 10 * one_voxel and over[1] < one_voxel, over
