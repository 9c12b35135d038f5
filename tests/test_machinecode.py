"""``framework.machinecode``: counting the instructions some CPUs run slowly in the kernels' machine code."""

import platform

import llvmlite.binding as llvm
import numba
import numpy as np
import pytest
import yaml

from kegon.framework import compilebench, machinecode

X86 = platform.machine().lower() in ("x86_64", "amd64")
AVX2 = X86 and "+avx2" in llvm.get_host_cpu_features().flatten()
JIT_ON = not numba.config.DISABLE_JIT

# lines as numba's inspect_asm prints them (AT&T syntax: the destination last)
ASM = """
	vmaskmovps	%ymm6, %ymm10, -32(%r8,%rax,4)
	vmaskmovps	-8(%rcx,%rdi,4), %xmm11, %xmm3
	vmovups	%zmm1, (%rax) {%k1}
	vmovups	64(%rax,%rcx), %zmm2 {%k1} {z}
	vgatherdps	%ymm1, (%rax,%ymm2,4), %ymm3
	vdivpd	832(%rsp), %ymm5, %ymm1
	divsd	%xmm1, %xmm2
	vmovups	%ymm3, -32(%r11,%r13,4)
	vmulpd	%ymm3, %ymm4, %ymm5
"""


@pytest.mark.jit_off
def test_counts_reads_masked_stores_and_loads_gathers_and_divisions():
    assert machinecode.counts(ASM) == {"masked_stores": 2, "masked_loads": 2, "gathers": 1, "divisions": 2}
    plain = "\tvmovups\t%ymm3, -32(%r11,%r13,4)\n\tvmovups\t(%rax), %ymm1\n\tvmulps\t%ymm1, %ymm2, %ymm3\n"
    assert machinecode.counts(plain) == dict.fromkeys(machinecode.PATTERNS, 0)


def _conditional_store(x, y, s):
    for k in range(x.size):
        if y[k] > 0.0:
            x[k] += s * y[k]


def _selected_into_line(x, y, s, line):
    for k in range(x.size):
        old = x[k]
        line[k] = old + s * y[k] if y[k] > 0.0 else old
    for k in range(x.size):
        x[k] = line[k]


@pytest.mark.skipif(not (JIT_ON and AVX2), reason="needs the JIT and an x86 CPU with AVX2")
def test_scan_finds_the_masked_store_of_a_conditional_store_and_none_once_selected_into_a_line():
    x, y = np.zeros(64, np.float32), np.linspace(-1.0, 1.0, 64).astype(np.float32)
    cond = numba.njit(_conditional_store)  # compiled here, not cached: numba inspects only what it compiled
    line = numba.njit(_selected_into_line)
    cond(x, y, np.float32(2.0))
    line(x, y, np.float32(2.0), np.empty_like(x))
    found = {f["kernel"].rsplit(".", 1)[1]: f for f in machinecode.scan(__name__)}
    assert found["_conditional_store"]["masked_stores"] >= 1
    assert found.get("_selected_into_line", {"masked_stores": 0})["masked_stores"] == 0


@pytest.mark.skipif(not (JIT_ON and X86), reason="needs the JIT and an x86 CPU")
def test_bench_compile_asm_lists_the_kernels_it_compiled(tmp_path):
    path = tmp_path / "scene.yaml"
    scene = {"schema_version": 1, "name": "terrain-only", "time": {"end": 0.04, "window": 0.02}}
    path.write_text(yaml.safe_dump({**scene, "components": {"terrain": {"impl": "basin-rock"}}}))
    r = compilebench.run(str(path), rounds=1, asm=True)
    assert r["one_process"]  # a second process's kernels could not be inspected here
    kernels = {f["kernel"].rsplit(".", 1)[1]: f for f in r["machine_code"]}
    # the rock's signed distance divides (its gradient normalised by the distance): in the compiled code
    assert kernels["signed_distance_points"]["divisions"] >= 1
