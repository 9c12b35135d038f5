"""The paper's question on a small sweep: how the rock's height shapes the cloud (what kegon shows).

Three rock heights (20, 40, 60 m) of the default scene at a coarse resolution (24 x 16 x 20 voxels,
1 m parcels, 50 ms windows, 15 s). kegon shows the paper's 'a lower rock makes the cloud spread more
over the rock': the share of the cloud beyond the crest falls by orders of magnitude as the rock
grows. The soaring height in front of the rock does not change with the height at 15 s (the cloud has
not yet reached the top of even the lowest rock), so no trend is asserted for it; see the README.
"""

import csv

import pytest
import yaml

from kegon.framework import api
from kegon.framework.sweep import sweep


@pytest.mark.parametrize("model", ["balanced", "paper"])
def test_lower_rock_spreads_more_cloud_over_it(model, tmp_path):
    data = api.load(None).resolved()
    data["time"] = {"start": 0.0, "end": 15.0, "window": 0.05}
    data["output"].update({"every": 15.0, "rerun": False, "record": ["measures", "stream"]})
    data["components"]["cloud"]["params"]["grid"] = [24, 16, 20]
    data["components"]["stream"]["params"]["spacing"] = 1.0
    data["components"]["atmosphere"]["params"]["buoyancy_model"] = model
    data["sweep"] = {"parameters": {"components.terrain.params.rock.height": [20.0, 40.0, 60.0]},
                     "replay": ["stream"]}
    path = tmp_path / "trend.yaml"
    path.write_text(yaml.safe_dump(data))
    out = sweep(path, out=tmp_path / "sweep", workers=2, progress=False)
    with open(out / "measures.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["completed"] * 3
    share = [float(r["measures.spreading_share"]) for r in rows]
    assert share[0] > 10 * share[1] > 100 * share[2] > 0, share  # measured: 2e-8, 2e-11, 2e-16 (balanced)
