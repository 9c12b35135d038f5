"""Every file in scenarios/ validates and smoke-runs for a few windows; study files validate."""

from pathlib import Path

import numpy as np
import pytest

from kegon.framework import api, scenario
from kegon.framework.scheduler import Simulation
from kegon.framework.study import load_study

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SCENES = sorted(p for p in SCENARIOS.glob("*.yaml") if not p.name.startswith("study-"))
STUDIES = sorted(SCENARIOS.glob("study-*.yaml"))


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_scene_validates_and_runs_a_few_windows(path):
    setup = api.load(path)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    for _ in range(2):
        sim.step_window()
    for name, outs in sim.published.items():
        for port, value in outs.items():
            if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                assert np.isfinite(value).all(), f"{path.name}: {name}.{port}"


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.stem)
def test_study_settings_validate(path):
    study, base = load_study(path)
    for s in (study.reference, *study.settings):
        api.load(base, [*study.set, *s.set])


def test_the_default_scene_ships_inside_the_package():
    path = scenario.default_path()
    assert path.is_file() and path.read_text() == (SCENARIOS / "kegon-falls.yaml").read_text()
    assert api.load(None).scenario.name == "kegon-falls"


def test_sweeps_name_the_paper_variants():
    for name, key in (("fig4-slope60", "rock.width"), ("fig4-width110", "rock.slope_deg")):
        sc = api.load(SCENARIOS / f"{name}.yaml").scenario
        heights = sc.sweep.parameters["components.terrain.params.rock.height"]
        assert heights == [20.0, 40.0, 60.0] and len(sc.sweep.parameters[f"components.terrain.params.{key}"]) == 3
        assert sc.sweep.seeds == "shared"  # the variants differ only by the rock
