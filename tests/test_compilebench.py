"""``kegon bench compile``: a cold compile from an empty numba cache, then a warm start that compiles nothing."""

import os
import subprocess
import sys

import numba
import pytest
import yaml

from kegon.framework import compilebench

# the terrain alone: a few kernels, compiled in seconds
TERRAIN_ONLY = {
    "schema_version": 1,
    "name": "terrain-only",
    "time": {"end": 0.04, "window": 0.02},
    "components": {"terrain": {"impl": "basin-rock"}},
}


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="with the JIT off nothing compiles")
def test_a_cold_round_compiles_and_the_warm_one_after_it_loads_every_kernel(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(TERRAIN_ONLY))
    r = compilebench.run(str(path), rounds=1)
    (cold,) = r["cold"]
    # the empty cache: the terrain's distance kernel for points (and what it calls) is compiled in the run's process
    assert cold["kernels_compiled"] >= 1 and "signed_distance_points" in {k for k, _ in cold["slowest"]}
    assert cold["ready_s"] > 0 and cold["by_component"].keys() == {"terrain", "(scheduler)"}  # and the NaN guard's
    # the same cache in a new process: numba serves every kernel, none compiles again
    assert r["warm_kernels_compiled"] == 0 and r["not_cached"] == []
    assert r["scenario"] == "terrain-only" and r["host"]["cpus"] >= 1


@pytest.mark.parametrize(
    ("extra", "env", "named"),
    [(["--set", "time.window=-1"], {}, "time.window"), ([], {"NUMBA_DISABLE_JIT": "1"}, "NUMBA_DISABLE_JIT")],
)
def test_bad_input_is_reported_before_any_process_starts(tmp_path, extra, env, named):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(TERRAIN_ONLY))
    out = subprocess.run(
        [sys.executable, "-m", "kegon.framework.cli", "bench", "compile", str(path), *extra],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **env},
    )
    assert out.returncode == 2, out.stderr
    assert named in out.stderr and "Traceback" not in out.stderr and "round" not in out.stderr
