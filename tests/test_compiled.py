"""First-run compilation: announced once with progress, compiled in parallel worker processes,
then cached (fresh numba cache dir)."""

import os
import subprocess
import sys

import pytest

SCRIPT = """
from mcdpr_sim import compiled
layers = list(compiled.KERNEL_MODULES)
assert compiled.uncached_layers() == layers, compiled.uncached_layers()
assert sorted(compiled.warm_up(progress=False, jobs=2)) == sorted(layers)
assert compiled.uncached_layers() == [], compiled.uncached_layers()
# Every module listed has kernels its layer's warm-up compiles (else it is listed under the wrong layer).
for layer, modules in compiled.KERNEL_MODULES.items():
    for m in modules:
        assert compiled._warmed_kernels(m), f"{layer}: the warm-up compiles no kernel of {m}"
# Kernels no warm-up calls: compiled on first use, without the notice (said here, not an error).
print({layer: compiled.uncached_kernels(layer, every=True) for layer in layers})
"""


def test_warm_up_compiles_every_kernel_once_and_says_so(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    first = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=600)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count("compiling the numba kernels") == 1 and "in 2 processes" in first.stderr
    again = subprocess.run([sys.executable, "-c", "from mcdpr_sim import compiled; print(compiled.warm_up())"],
                           capture_output=True, text=True, env=env, timeout=120)
    assert again.returncode == 0 and again.stdout.strip() == "[]" and again.stderr == "", again.stderr


def test_a_failing_worker_names_its_layer_and_its_error():
    from tqdm import tqdm

    from mcdpr_sim import compiled

    with pytest.raises(RuntimeError, match=r"(?s)no_such_layer \(exit 1\):.*KeyError: 'no_such_layer'"):
        compiled._warm_parallel(["no_such_layer", "no_such_layer"], 2, tqdm(disable=True))
