"""Sweeps on a dask LocalCluster: variants, replay of sources, failures kept apart, reruns skip."""

import csv
import json

import numpy as np
import pytest
import yaml
from conftest import source_sink, toy_pair

from kegon.framework import api
from kegon.framework.sweep import sweep


def read_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_sweep_replays_the_source_and_tabulates_final_scalars(tmp_path):
    data = source_sink(end=1.0, window=0.1)
    data["sweep"] = {"parameters": {"components.sink.params.max_step": [0.05, 0.1]}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = sweep(path, out=tmp_path / "sweep", workers=2, progress=False)
    rows = read_rows(out / "measures.csv")
    assert [r["status"] for r in rows] == ["completed", "completed"]
    # the source ran once, alone, and every variant replayed it
    assert json.loads((out / "sources" / "summary.json").read_text())["built"] == ["source"]
    for r in rows:
        scen = yaml.safe_load((out / r["variant"] / "scenario.yaml").read_text())
        assert scen["components"]["source"]["impl"] == "replay"
    direct = api.run(source_sink(end=1.0, window=0.1), out=tmp_path / "direct", progress=False)
    z = float(direct.fields("sink")["z"].values[-1])
    assert all(float(r["sink.z"]) == pytest.approx(z, rel=0, abs=0) for r in rows)
    assert (out / "sink_z.png").stat().st_size > 0


def test_failed_variant_is_reported_and_rerun_skips_the_completed(tmp_path):
    data = toy_pair(window=0.1, end=1.0, netcdf=True)
    data["sweep"] = {"parameters": {"components.right.params.nan_after": [None, 0.35]}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = sweep(path, out=tmp_path / "sweep", workers=2, progress=False)
    rows = read_rows(out / "measures.csv")
    assert [r["status"] for r in rows] == ["completed", "failed"]
    first = out / rows[0]["variant"] / "summary.json"
    stamp = first.stat().st_mtime_ns
    sweep(path, out=tmp_path / "sweep", workers=1, progress=False)
    assert first.stat().st_mtime_ns == stamp  # not run again
    rows = read_rows(out / "measures.csv")
    assert rows[0]["status"] == "completed" and rows[1]["status"] == "failed"


@pytest.mark.parametrize("mode", ["shared", "spawn"])
def test_variants_share_the_seed_or_get_independent_reproducible_ones(tmp_path, mode):
    data = toy_pair(window=0.5, end=1.0)
    data["seed"] = 7
    data["sweep"] = {"parameters": {"components.left.params.a": [-1.0, -2.0]}, "mode": "zip", "seeds": mode}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = sweep(path, out=tmp_path / "sweep", workers=1, progress=False)
    seeds = [
        yaml.safe_load((out / r["variant"] / "scenario.yaml").read_text())["seed"]
        for r in read_rows(out / "measures.csv")
    ]
    expected = [7, 7] if mode == "shared" else [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(7).spawn(2)]
    assert seeds == expected


def test_sweeping_the_seed_repeats_a_variant_with_other_draws(tmp_path):
    data = toy_pair(window=0.5, end=1.0)
    data["sweep"] = {"parameters": {"seed": [3, 4]}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = sweep(path, out=tmp_path / "sweep", workers=1, progress=False)
    seeds = [
        yaml.safe_load((out / r["variant"] / "scenario.yaml").read_text())["seed"]
        for r in read_rows(out / "measures.csv")
    ]
    assert seeds == [3, 4]


def test_sweep_progress_shows_each_variant_and_the_dashboard(tmp_path, capsys):
    data = toy_pair(window=0.1, end=2.0)
    data["components"]["left"]["params"]["delay"] = 0.1  # 20 windows of 0.1 s wall each
    data["sweep"] = {"parameters": {"components.left.params.a": [-1.0, -2.0]}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    capsys.readouterr()
    out = sweep(path, out=tmp_path / "sweep", workers=2, progress=True)
    err = capsys.readouterr().err
    assert "dask dashboard: http://" in err
    for r in read_rows(out / "measures.csv"):
        assert f"{r['variant']}: running (20 windows" in err and f"{r['variant']}: completed" in err
        progress = json.loads((out / r["variant"] / "progress.json").read_text())
        assert progress["phase"] == "completed" and progress["windows"] == 20
    assert "40/40" in err  # the bar counts the windows of every variant


def test_every_variant_is_its_own_recording(tmp_path):
    import rerun as rr

    data = toy_pair(window=0.5, end=1.0, rerun=True)
    data["sweep"] = {"parameters": {"components.left.params.a": [-1.0, -2.0]}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = sweep(path, out=tmp_path / "sweep", workers=1, progress=False)
    ids = []
    for r in read_rows(out / "measures.csv"):
        [entry] = rr.chunk.RrdReader(str(out / r["variant"] / "run.rrd")).recordings()
        assert entry.recording_id == json.loads((out / r["variant"] / "kegon-run.json").read_text())["recording_id"]
        ids.append(entry.recording_id)
    assert len(set(ids)) == 2
