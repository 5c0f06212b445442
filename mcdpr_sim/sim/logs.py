"""Simulation log files (``.npz``): a JSON header (schema, robot, options, names, units)
and the 1 kHz arrays, written atomically and byte-identically for identical inputs.

``read_log`` trusts nothing in the file: whatever is wrong with it (not a zip, truncated,
no header, a header that is not a JSON object, another schema, a missing array, an array
of the wrong shape or dtype, an object array, an entry that claims more data than it holds,
more than ``MAX_UNCOMPRESSED_BYTES`` of data) raises ``LogFileError``, whose one-line
message names the file, what is wrong and the fix. Nothing is unpickled (``allow_pickle``
is never set) and nothing is decompressed before the sizes in the zip directory are checked.
"""

from __future__ import annotations

import json
import os
import stat
import zipfile
import zlib
from pathlib import Path

import numpy as np

from mcdpr_sim.robot.errors import InputError

LOG_SCHEMA = "mcdpr-sim/log"


LOG_VERSION = 1


_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

#: Largest total uncompressed size (bytes) of a log's entries that ``read_log`` decompresses.
#: A run logs about 0.8 kB per 1 ms step (about 100 float64 columns), so 2 GiB holds a
#: run of about 45 min of simulated time, far beyond any plan (the paper case: 12 s, 7 MB).
#: Deflate compresses zeros about 1000:1, so a small file can claim terabytes: the limit
#: is checked on the zip directory's sizes, before anything is decompressed.
MAX_UNCOMPRESSED_BYTES = 2 * 1024 ** 3

#: The fix printed with every error.
FIX = "make one with `mcdpr simulate PLAN --out LOG.npz`"

#: Arrays of a log, by kind of row count: "N" one row per step, "M" one per margin step,
#: and the number of columns (None: 1-D; a header ``names`` key whose length it is; or a number).
#: Value: (dtype kinds allowed, row count, columns).
_FLOAT, _INT, _BOOL = "f", "iu", "b"
ARRAYS: dict[str, tuple[str, str, object]] = {
    "time": (_FLOAT, "N", None), "point": (_INT, "N", None),
    "pose": (_FLOAT, "N", 3), "pose_ref": (_FLOAT, "N", 3), "twist": (_FLOAT, "N", 3), "twist_ref": (_FLOAT, "N", 3),
    "rho": (_FLOAT, "N", "bases"), "rho_dot": (_FLOAT, "N", "bases"), "rho_ref": (_FLOAT, "N", "bases"),
    "tilt": (_FLOAT, "N", "bases"), "qpos": (_FLOAT, "N", "nq"),
    "tau": (_FLOAT, "N", "cables"), "length": (_FLOAT, "N", "cables"),
    "foot_force": (_FLOAT, "N", "feet"), "foot_clearance": (_FLOAT, "N", "feet"),
    "w_ff": (_FLOAT, "N", 3), "w_cmd": (_FLOAT, "N", 3), "w_dist": (_FLOAT, "N", 3),
    "residual": (_FLOAT, "N", None), "status": (_INT, "N", None), "active": (_BOOL, "N", "rows"),
    "m_tip_left": (_FLOAT, "N", "bases"), "m_tip_right": (_FLOAT, "N", "bases"),
    "margin_step": (_INT, "M", None), "mu": (_FLOAT, "M", None), "mu_cables": (_FLOAT, "M", None),
    "nu": (_FLOAT, "M", None),
}
#: Arrays only some logs have, checked the same way when present: the elastic cable model's
#: (``sim.runner``: commanded tensions, drum speeds, references, torques, free lengths, drive flags).
OPTIONAL_ARRAYS: dict[str, tuple[str, str, object]] = {
    "tau_cmd": (_FLOAT, "N", "cables"), "winch_speed": (_FLOAT, "N", "cables"),
    "winch_speed_ref": (_FLOAT, "N", "cables"), "winch_torque": (_FLOAT, "N", "cables"),
    "free_length": (_FLOAT, "N", "cables"), "speed_limited": (_BOOL, "N", "cables"),
}
#: Arrays of runs with a friction-held base (``sim.runner``, issue 13), checked the same way when
#: present: applied drive force, traction limit, reference base speed, whether the traction bound,
#: the feet's tangential ground force.
FRICTION_ARRAYS: dict[str, tuple[str, str, object]] = {
    "drive_force": (_FLOAT, "N", "bases"), "traction_limit": (_FLOAT, "N", "bases"),
    "rho_dot_ref": (_FLOAT, "N", "bases"), "traction_limited": (_BOOL, "N", "bases"),
    "foot_tangential": (_FLOAT, "N", "feet"),
}

#: Arrays of newer logs (absent from older ones), checked the same way when present: the platform
#: mass the simulator set (kg; a plan's picked object added to it), which the videos draw.
MASS_ARRAYS: dict[str, tuple[str, str, object]] = {"platform_mass": (_FLOAT, "N", None)}

#: Header keys every log has, with their JSON types.
HEADER_KEYS = {"schema": str, "schema_version": int, "n_steps": int, "dt": (int, float), "names": dict,
               "inputs": dict, "events": list, "stop": dict}


class LogFileError(InputError):
    """A file that is not a readable simulation log; the message names the file, the fault and the fix."""


def write_log(path, header: dict, arrays: dict) -> Path:
    """Write the log atomically (temp file in the same folder, then rename); returns the path.

    Byte-identical for identical inputs (fixed zip timestamps, sorted entries).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            entries = {"header": np.frombuffer(json.dumps(header, sort_keys=True, allow_nan=True).encode(), np.uint8)}
            entries.update(arrays)
            for name in sorted(entries):
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                with zf.open(info, "w", force_zip64=True) as f:
                    np.lib.format.write_array(f, np.ascontiguousarray(entries[name]), allow_pickle=False)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# --------------------------------------------------------------------------- reading


def _fail(path, what: str) -> LogFileError:
    return LogFileError(f"{path}: not a simulation log this mcdpr-sim can read: {what}; {FIX}")


#: What reading a damaged zip entry can raise (CRC and deflate errors, short reads, bad
#: .npy headers, compression methods or encryption zipfile does not support).
_READ_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, NotImplementedError,
                RuntimeError, KeyError, SyntaxError)


def _read_entry(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path) -> np.ndarray:
    """One .npy entry, its header checked against the entry's size before the data is read."""
    name = info.filename
    try:
        with zf.open(info) as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise _fail(path, f"entry {name} is not a .npy array this reader knows (format "
                                  f"{version[0]}.{version[1]}; it reads 1.0 and 2.0)")
            if dtype.hasobject:
                raise _fail(path, f"entry {name} holds Python objects (pickled data is never loaded)")
            count = int(np.prod(shape, dtype=np.int64)) if shape else 1
            nbytes = count * dtype.itemsize
            held = info.file_size - f.tell()
            if nbytes != held:
                raise _fail(path, f"entry {name} declares shape {shape} {dtype} ({nbytes} bytes) "
                                  f"but holds {held} bytes")
            buf = bytearray(nbytes)
            got = f.readinto(buf) if nbytes else 0
            if got != nbytes:
                raise _fail(path, f"entry {name} is truncated ({got} of {nbytes} bytes)")
    except LogFileError:
        raise
    except _READ_ERRORS as exc:
        raise _fail(path, f"entry {name} is damaged ({type(exc).__name__}: {exc})") from None
    return np.frombuffer(buf, dtype=dtype, count=count).reshape(shape, order="F" if fortran else "C")


def _check_header(header, path) -> dict:
    if not isinstance(header, dict):
        raise _fail(path, f"the header is a JSON {type(header).__name__}, not an object")
    if header.get("schema") != LOG_SCHEMA:
        raise _fail(path, f"schema {header.get('schema')!r}, not {LOG_SCHEMA!r}")
    v = header.get("schema_version")
    if isinstance(v, int) and not isinstance(v, bool) and v > LOG_VERSION:
        raise LogFileError(f"{path}: log schema version {v} is newer than this mcdpr-sim reads "
                           f"({LOG_VERSION}); upgrade mcdpr-sim or simulate again with this one")
    for key, typ in HEADER_KEYS.items():
        val = header.get(key)
        if not isinstance(val, typ) or isinstance(val, bool):
            raise _fail(path, f"header field {key!r} is {type(val).__name__ if key in header else 'missing'}"
                              f" (expected {getattr(typ, '__name__', 'number')})")
    if v != LOG_VERSION:
        raise _fail(path, f"schema_version {v} (this reader knows {LOG_VERSION})")
    if header["n_steps"] < 0:
        raise _fail(path, f"header n_steps = {header['n_steps']} < 0")
    for key in ("bases", "cables", "feet", "rows"):
        if not isinstance(header["names"].get(key), list):
            raise _fail(path, f"header names.{key} is missing or not a list")
    return header


def _check_arrays(arrays: dict, header: dict, path) -> None:
    """Every array present, of its dtype kind and shape; all on the same step count."""
    N = header["n_steps"]
    names = header["names"]
    M = arrays["margin_step"].shape[0] if arrays["margin_step"].ndim == 1 else -1
    nq = arrays["qpos"].shape[1] if arrays["qpos"].ndim == 2 else -1
    for key, (kinds, rows, cols) in {**ARRAYS, **OPTIONAL_ARRAYS, **FRICTION_ARRAYS, **MASS_ARRAYS}.items():
        if key not in arrays:                          # an optional array this log does not have
            continue
        a = arrays[key]
        if a.dtype.kind not in kinds:
            raise _fail(path, f"array {key!r} has dtype {a.dtype} (expected {_KIND_NAMES[kinds]})")
        n_rows = N if rows == "N" else M
        n_cols = nq if cols == "nq" else len(names[cols]) if isinstance(cols, str) else cols
        want = (n_rows,) if cols is None else (n_rows, n_cols)
        if a.shape != want or (cols == "nq" and nq < 1):
            what = "one row per step, n_steps" if rows == "N" else "one row per margin step, M"
            raise _fail(path, f"array {key!r} has shape {a.shape}, expected {want} "
                              f"({what} = {n_rows})")
    ms = arrays["margin_step"]
    if ms.size and (ms.min() < 0 or ms.max() >= N):
        raise _fail(path, f"margin_step holds steps outside 0..{N - 1}")


_KIND_NAMES = {_FLOAT: "floating point", _INT: "integer", _BOOL: "bool"}


def read_log(path) -> tuple[dict, dict]:
    """(header, arrays) of a log file written by ``write_log``; raises LogFileError (module doc).

    Checks, in order: a regular file; a zip whose entries' uncompressed sizes add up to at
    most ``MAX_UNCOMPRESSED_BYTES``; a ``header.npy`` of UTF-8 JSON, an object with this
    schema and version; every array of ``ARRAYS`` (and of ``OPTIONAL_ARRAYS`` that the file
    has), each .npy header consistent with its entry's size, of its dtype kind and shape
    (n_steps rows per step array, one count M for the margin arrays, columns from the
    header's names). Other entries are ignored.
    The arrays are writable copies.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise LogFileError(f"no such log file {str(path)!r}; {FIX}") from None
    except OSError as exc:
        raise LogFileError(f"{path}: cannot be read ({exc.strerror}); {FIX}") from None
    if stat.S_ISDIR(st.st_mode):
        raise LogFileError(f"{path} is a folder, not a log file; give the .npz file ({FIX})")
    if not stat.S_ISREG(st.st_mode):
        raise LogFileError(f"{path} is not a regular file; give the .npz log file ({FIX})")
    if st.st_size == 0:
        raise _fail(path, "the file is empty")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise _fail(path, "not a zip (.npz) file, or a truncated one") from None
    except (OSError, ValueError, EOFError, NotImplementedError) as exc:
        raise _fail(path, f"its zip directory cannot be read ({type(exc).__name__}: {exc})") from None
    with zf:
        infos = {}
        for info in zf.infolist():
            infos.setdefault(info.filename, info)
        total = sum(i.file_size for i in zf.infolist())
        if total > MAX_UNCOMPRESSED_BYTES:
            raise LogFileError(f"{path}: refused: its entries would decompress to {total} bytes, more than the "
                               f"{MAX_UNCOMPRESSED_BYTES} bytes (2 GiB, about 45 min of 1 kHz log) a log can hold; "
                               f"a zip bomb or not a log; {FIX}")
        if "header.npy" not in infos:
            what = "a plain .npz without the mcdpr header" if any(n.endswith(".npy") for n in infos) else \
                "a zip without header.npy"
            raise _fail(path, what)
        raw = _read_entry(zf, infos["header.npy"], path)
        if raw.dtype != np.uint8 or raw.ndim != 1:
            raise _fail(path, f"header.npy is {raw.dtype} {raw.shape}, not UTF-8 bytes")
        try:
            header = json.loads(raw.tobytes().decode("utf-8"))
        except UnicodeDecodeError:
            raise _fail(path, "header.npy is not UTF-8 text") from None
        except (ValueError, RecursionError) as exc:
            raise _fail(path, f"header.npy is not JSON ({type(exc).__name__})") from None
        _check_header(header, path)
        missing = [k for k in ARRAYS if f"{k}.npy" not in infos]
        if missing:
            raise _fail(path, f"arrays missing: {', '.join(missing)}")
        arrays = {k: _read_entry(zf, infos[f"{k}.npy"], path) for k in ARRAYS}
        arrays.update({k: _read_entry(zf, infos[f"{k}.npy"], path)
                       for k in (*OPTIONAL_ARRAYS, *FRICTION_ARRAYS, *MASS_ARRAYS) if f"{k}.npy" in infos})
    _check_arrays(arrays, header, path)
    return header, arrays


def log_events(header: dict, path) -> list:
    """The header's events as ``events.Event`` objects; raises LogFileError when one is malformed."""
    from mcdpr_sim.sim.events import Event

    out = []
    for k, d in enumerate(header.get("events", [])):
        try:
            e = Event.from_dict(d)
            float(e.time), float(e.onset if e.onset is not None else e.time)
        except (KeyError, TypeError, ValueError, AttributeError):
            raise _fail(path, f"header events[{k}] is not an event ({str(d)[:80]})") from None
        out.append(e)
    return out
