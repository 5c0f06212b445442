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

    with pytest.raises(compiled.WarmUpError, match=r"^[^\n]*no_such_layer \(exit 1\): KeyError: 'no_such_layer'$") as e:
        compiled._warm_parallel(["no_such_layer", "no_such_layer"], 2, tqdm(disable=True))
    assert "Traceback" in e.value.log                     # the whole end of the log, for -v


def test_cli_says_a_failed_or_interrupted_warm_up_in_one_line(monkeypatch, capsys):
    from mcdpr_sim import cli, compiled

    for exc, rc, needle in ((compiled.WarmUpError([("planner", 1, "Traceback ...\nMemoryError")]), 1,
                             "planner (exit 1): MemoryError"), (KeyboardInterrupt(), 130, "interrupted")):
        def boom(*_a, exc=exc, **_k):
            raise exc
        monkeypatch.setattr(cli, "warm_up", boom)
        with pytest.raises(SystemExit) as e:
            cli._warm_up(type("A", (), {"quiet": True})(), ("planner",))
        err = capsys.readouterr().err
        assert e.value.code == rc and needle in err and len(err.strip().splitlines()) == 1, err
