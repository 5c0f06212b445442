"""Hostile log files for ``mcdpr render LOG``: corrupt, truncated, foreign, lying, bombs.

Every case must end with exit status 2 and one stderr line naming the file and the fix,
before anything is rendered (``render_run`` fails the test if reached), with no video or
still left behind and the log file itself unchanged. One valid 20-step log is simulated
per module; the cases are made from its bytes, header and arrays.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import snapshot

from mcdpr_sim.sim import logs


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """(path, header, arrays) of a valid 20-step log (a static hold of the default robot)."""
    from mcdpr_sim.robot import default_robot
    from mcdpr_sim.sim.runner import WrenchRamp, run_scenario

    path = tmp_path_factory.mktemp("log") / "run.npz"
    run_scenario(default_robot(), np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]),
                 WrenchRamp((0.0, 9.81, 0.0), (0.0, 0.0, 0.0), 0.0), duration=0.02, out=path)
    header, arrays = logs.read_log(path)
    return path, header, {k: np.array(v) for k, v in arrays.items()}


def _npy(a: np.ndarray, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=allow_pickle)
    return buf.getvalue()


def _header_bytes(header) -> bytes:
    return _npy(np.frombuffer(json.dumps(header).encode(), np.uint8))


def _zip(path: Path, entries: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)


def _entries(header, arrays, **changes) -> dict[str, bytes]:
    """The log's entries with arrays replaced (an ndarray), removed (None) or raw bytes."""
    out = {"header.npy": _header_bytes(header) if not isinstance(header, bytes) else header}
    for k, v in arrays.items():
        v = changes.get(k, v)
        if v is not None:
            out[f"{k}.npy"] = v if isinstance(v, bytes) else _npy(v)
    for k, v in changes.items():
        if k not in arrays and v is not None:
            out[f"{k}.npy"] = v if isinstance(v, bytes) else _npy(v)
    return out


def _with_header(h, a, **edit):
    h = json.loads(json.dumps(h))
    for k, v in edit.items():
        if v is None:
            h.pop(k, None)
        else:
            h[k] = v
    return _entries(h, a)


def _lying_npy(a) -> bytes:
    """A .npy header that claims a billion float64 over 20 bytes of data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 9,)})
    return buf.getvalue() + b"\0" * 20


def _bomb(path: Path, h, a) -> None:
    """A valid log whose zip directory says header.npy decompresses to 3.75 GiB (patched sizes).

    A real deflate bomb of that size takes seconds to build; the reader must refuse on the
    directory's numbers before decompressing anything, so the patched directory is the test.
    """
    _zip(path, _entries(h, a))
    raw = bytearray(path.read_bytes())
    k = raw.find(b"PK\x01\x02")                              # first central directory entry
    while k >= 0:
        name_len = struct.unpack_from("<H", raw, k + 28)[0]
        if raw[k + 46:k + 46 + name_len] == b"header.npy":
            struct.pack_into("<I", raw, k + 24, 0xF0000000)   # uncompressed size
        k = raw.find(b"PK\x01\x02", k + 4)
    path.write_bytes(bytes(raw))


def _flip_data(path: Path, h, a) -> None:
    """A zip whose qpos entry's data is damaged (stored, so the CRC check catches it on read)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
        for name, data in _entries(h, a).items():
            zf.writestr(name, data)
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("qpos.npy")
    raw = bytearray(path.read_bytes())
    name_len, extra_len = struct.unpack_from("<HH", raw, info.header_offset + 26)
    start = info.header_offset + 30 + name_len + extra_len + 200       # past the .npy header, in the data
    raw[start] ^= 0xFF
    path.write_bytes(bytes(raw))


def _make(kind: str, path: Path, valid) -> Path:
    src, h, a = valid
    good = src.read_bytes()
    N = h["n_steps"]
    write = {
        "empty": lambda: path.write_bytes(b""),
        "text": lambda: path.write_text("time,tau\n0,1\n"),
        "random-bytes": lambda: path.write_bytes(np.random.default_rng(0).bytes(4096)),
        "truncated-half": lambda: path.write_bytes(good[: len(good) // 2]),
        "truncated-tail": lambda: path.write_bytes(good[:-30]),
        "zip-without-header": lambda: _zip(path, {"readme.txt": b"hello"}),
        "plain-np-savez": lambda: np.savez(path, time=np.arange(3.0), qpos=np.zeros((3, 9))),
        "header-float-array": lambda: _zip(path, {**_entries(h, a), "header.npy": _npy(np.zeros(4))}),
        "header-not-json": lambda: _zip(path, _entries(_npy(np.frombuffer(b"not json {", np.uint8)), a)),
        "header-not-utf8": lambda: _zip(path, _entries(_npy(np.frombuffer(b"\xff\xfe\x00", np.uint8)), a)),
        "header-list": lambda: _zip(path, _entries([1, 2], a)),
        "header-string": lambda: _zip(path, _entries("a log", a)),
        "wrong-schema": lambda: _zip(path, _with_header(h, a, schema="mcdpr-sim/plan")),
        "newer-version": lambda: _zip(path, _with_header(h, a, schema_version=99)),
        "no-names": lambda: _zip(path, _with_header(h, a, names=None)),
        "n-steps-text": lambda: _zip(path, _with_header(h, a, n_steps="20")),
        "n-steps-negative": lambda: _zip(path, _with_header(h, a, n_steps=-1)),
        "no-inputs": lambda: _zip(path, _with_header(h, a, inputs=None)),
        "missing-array": lambda: _zip(path, _entries(h, a, tau=None)),
        "wrong-columns": lambda: _zip(path, _entries(h, a, tau=np.zeros((N, 3)))),
        "wrong-step-count": lambda: _zip(path, _entries(h, a, time=a["time"][:-1])),
        "string-dtype": lambda: _zip(path, _entries(h, a, time=a["time"].astype(str))),
        "complex-dtype": lambda: _zip(path, _entries(h, a, qpos=a["qpos"].astype(complex))),
        "object-array": lambda: _zip(path, _entries(h, a, qpos=_npy(a["qpos"].astype(object), True))),
        "lying-npy-header": lambda: _zip(path, _entries(h, a, mu=_lying_npy(a["mu"]))),
        "npy-garbage": lambda: _zip(path, _entries(h, a, mu=b"\x93NUMPY garbage")),
        "zip-bomb": lambda: _bomb(path, h, a),
        "damaged-entry": lambda: _flip_data(path, h, a),
        "margin-step-outside": lambda: _zip(path, _entries(h, a, margin_step=a["margin_step"] + 10 * N)),
        "bad-event": lambda: _zip(path, _with_header(h, a, events=[{"cause": "meteor", "time": 0}])),
        "no-steps": lambda: _zip(path, _entries({**h, "n_steps": 0}, {k: v[:0] for k, v in a.items()})),
        "time-backwards": lambda: _zip(path, _entries(h, a, time=a["time"][::-1].copy())),
        "qpos-nan": lambda: _zip(path, _entries(h, a, qpos=np.where(a["qpos"] == a["qpos"], np.nan, 0.0))),
        "qpos-columns": lambda: _zip(path, _entries(h, a, qpos=np.zeros((N, 5)))),
    }
    if kind == "folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "missing":
        pass
    else:
        write[kind]()
    return path


#: (kind, words the error line must hold).
CASES = [
    ("empty", ["empty"]), ("text", ["not a zip"]), ("random-bytes", ["not a zip"]),
    ("truncated-half", ["truncated"]), ("truncated-tail", ["truncated"]),
    ("zip-without-header", ["without header.npy"]), ("plain-np-savez", ["plain .npz"]),
    ("header-float-array", ["not UTF-8 bytes"]), ("header-not-json", ["not JSON"]),
    ("header-not-utf8", ["not UTF-8"]), ("header-list", ["not an object"]), ("header-string", ["not an object"]),
    ("wrong-schema", ["schema 'mcdpr-sim/plan'"]), ("newer-version", ["version 99", "upgrade"]),
    ("no-names", ["'names'"]), ("n-steps-text", ["'n_steps'"]), ("n-steps-negative", ["n_steps"]),
    ("no-inputs", ["'inputs'"]),
    ("missing-array", ["missing: tau"]), ("wrong-columns", ["'tau'", "shape"]),
    ("wrong-step-count", ["'time'", "n_steps"]), ("string-dtype", ["'time'", "dtype"]),
    ("complex-dtype", ["'qpos'", "dtype"]), ("object-array", ["qpos.npy", "objects"]),
    ("lying-npy-header", ["mu.npy", "declares"]), ("npy-garbage", ["mu.npy"]),
    ("zip-bomb", ["refused", "bytes", "2 GiB"]), ("damaged-entry", ["qpos.npy", "damaged"]),
    ("margin-step-outside", ["margin_step"]), ("bad-event", ["events[0]"]),
    ("no-steps", ["no steps"]), ("time-backwards", ["strictly increasing"]),
    ("qpos-nan", ["NaN"]), ("qpos-columns", ["qpos has 5 columns"]),
    ("folder", ["is a folder"]), ("fifo", ["not a regular file"]), ("missing", ["no such log file"]),
]


def _no_render(monkeypatch):
    from mcdpr_sim.render import replay

    def refuse(*_a, **_k):
        raise AssertionError("rendering started on a log that should have been refused")
    monkeypatch.setattr(replay, "render_run", refuse)


@pytest.mark.parametrize("kind, needles", CASES, ids=[c[0] for c in CASES])
def test_hostile_log(hostile, monkeypatch, tmp_path, valid, kind, needles):
    _no_render(monkeypatch)
    log = _make(kind, tmp_path / "bad.npz", valid)
    before = snapshot(tmp_path) if kind != "fifo" else None
    out = hostile(["render", log, "--out", tmp_path / "v.mp4"])
    out.assert_clean_error(str(log), *needles)
    assert "mcdpr simulate" in out.err or kind in ("newer-version", "qpos-columns")
    assert not (tmp_path / "v.mp4").exists() and not (tmp_path / "v.png").exists()
    if before is not None:
        assert snapshot(tmp_path) == before


def test_case_count():
    assert len(CASES) >= 24


def test_read_log_raises_one_error_type(valid, tmp_path):
    """Library callers catch one type (an InputError, so a ValueError too)."""
    from mcdpr_sim.robot.errors import InputError

    for kind in ("truncated-half", "object-array", "zip-bomb", "wrong-step-count"):
        p = _make(kind, tmp_path / f"{kind}.npz", valid)
        with pytest.raises(logs.LogFileError) as e:
            logs.read_log(p)
        assert isinstance(e.value, InputError) and str(p) in str(e.value)


def test_valid_log_round_trips_with_writable_arrays(valid):
    path, header, arrays = valid
    h, a = logs.read_log(path)
    assert h == header and set(logs.ARRAYS) <= set(a) <= set(logs.ARRAYS) | set(logs.MASS_ARRAYS)
    for k in a:
        np.testing.assert_array_equal(a[k], arrays[k])
        assert a[k].flags.writeable
