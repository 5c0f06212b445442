"""Simulation log files (``.npz``): a JSON header (schema, robot, options, names, units)
and the 1 kHz arrays, written atomically and byte-identically for identical inputs."""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

LOG_SCHEMA = "mcdpr-sim/log"


LOG_VERSION = 1


_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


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


def read_log(path) -> tuple[dict, dict]:
    """(header, arrays) of a log file written by ``write_log``."""
    with np.load(Path(path), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "header"}
        header = json.loads(z["header"].tobytes().decode())
    if header.get("schema") != LOG_SCHEMA:
        raise ValueError(f"{path}: not a simulation log (schema {header.get('schema')!r})")
    return header, arrays

