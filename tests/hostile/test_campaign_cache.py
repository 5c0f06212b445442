"""Hostile campaign cache: a hand-corrupted ``cases/<key>.json`` never changes the report.

One tiny clean campaign per module (light bases, tipping mode, 1 configuration x 2
directions, no plans); each case copies its folder, corrupts one cached case, reruns
and requires the same summary (runtime and cache counters aside), the rejection
counted under its reason, one stderr line naming the file, and a valid file again.
Also: stale temporary files of killed writers are removed (only those), and
summary.json, report.md and the figures are written through a temporary file and a rename.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path

import pytest

from mcdpr_sim.validation import campaign
from mcdpr_sim.validation.cases import case_key

SIZE = campaign.Size(1, 2, True, (), ())
GROUPS = (("light_bases", "tipping"),)      # two simulated cases, a tipping facet (foot_check) among them
CASES = campaign.static_cases(SIZE, groups=GROUPS)
KEYS = [case_key(c) for c in CASES]


def _run(out: Path) -> dict:
    campaign.run_campaign(out, workers=1, progress=False, size=SIZE, groups=GROUPS)
    return json.loads((out / "summary.json").read_text())


def _stable(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("runtime_s", "cache")}


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    summary = _run(out)
    assert summary["static"]["ran"] == len(CASES) == 2
    assert summary["cache"] == {"loaded": 0, "recomputed": 2, "rejected": {}, "temp_files_removed": 0}
    return out, summary


@pytest.fixture
def copy(clean, tmp_path):
    src, summary = clean
    out = tmp_path / "validation"
    shutil.copytree(src, out)
    return out, summary


# --------------------------------------------------------------------------- corruptions
# Each: (target file, the other case's file) -> None, and the rejection reason it must get.


def _edit(fn):
    def corrupt(p: Path, other: Path) -> None:
        d = json.loads(p.read_text())
        fn(d)
        p.write_text(json.dumps(d, allow_nan=True))
    return corrupt


def _set(path: str, value):
    def fn(d):
        *parents, last = path.split(".")
        for k in parents:
            d = d[k]
        d[last] = value(d[last]) if callable(value) else value
    return _edit(fn)


def _delete(path: str):
    def fn(d):
        *parents, last = path.split(".")
        for k in parents:
            d = d[k]
        del d[last]
    return _edit(fn)


def _write(text):
    return lambda p, other: p.write_bytes(text if isinstance(text, bytes) else text.encode())


def _other_case(p: Path, other: Path) -> None:
    shutil.copyfile(other, p)


def _other_case_rekeyed(p: Path, other: Path) -> None:
    d = json.loads(other.read_text())
    d["key"] = p.stem
    p.write_text(json.dumps(d, allow_nan=True))


def _cached_error(p: Path, other: Path) -> None:
    d = json.loads(p.read_text())
    p.write_text(json.dumps({"name": d["name"], "kind": "static", "error": "RuntimeError: boom", "key": p.stem,
                             "wall_s": 0.1}))


def _truncated(p: Path, other: Path) -> None:
    text = p.read_text()
    p.write_text(text[: len(text) // 2])


def _huge(p: Path, other: Path) -> None:
    p.write_text(p.read_text() + " " * campaign.MAX_CACHE_BYTES)     # still valid JSON, but no case is that big


def _unknown_base(p: Path, other: Path) -> None:
    text = p.read_text()
    assert "mb1 " in text
    p.write_text(text.replace("mb1 ", "zz "))      # every row renamed alike: consistent, but no such base


def _folder(p: Path, other: Path) -> None:
    p.unlink()
    p.mkdir()


CORRUPTIONS = {
    # A result flipped or edited while the fields it derives from say otherwise.
    "flipped_rows_match": (_set("rows_match", lambda v: not v), "inconsistent"),
    "flipped_kind_match": (_set("kind_match", lambda v: not v), "inconsistent"),
    "edited_onset_error": (_set("onset_error_rel", lambda v: 50 * v), "inconsistent"),
    "edited_simulated_s": (_set("simulated.s", lambda v: 1.2 * v), "inconsistent"),
    "marked_skipped": (_set("skipped", "the ray never leaves the AWS"), "inconsistent"),
    "flipped_foot_force": (_set("foot_check", lambda v: [{**f, "force_rel": 0.5} for f in v]), "inconsistent"),
    "unknown_base": (_unknown_base, "inconsistent"),
    "empty_object": (_write("{}"), "schema"),
    "other_case_file": (_other_case, "key mismatch"),
    "other_case_file_rekeyed": (_other_case_rekeyed, "case mismatch"),
    "renamed_case": (_set("name", "light_bases/tipping/s1c0d0"), "case mismatch"),
    "edited_case_inputs": (_set("case.direction", lambda v: [2 * x for x in v]), "case mismatch"),
    "nan_onset_error": (_set("onset_error_rel", math.nan), "schema"),
    "nan_predicted_s": (_set("predicted.s", math.nan), "schema"),
    "inf_tracking_error": (_set("tracking_error_max_m", math.inf), "schema"),
    "cached_error": (_cached_error, "cached error"),
    "truncated_json": (_truncated, "not JSON"),
    "non_object_list": (_write("[1, 2]"), "not an object"),
    "non_object_null": (_write("null"), "not an object"),
    "wrong_key": (_set("key", "0" * 24), "key mismatch"),
    "missing_predicted": (_delete("predicted"), "schema"),
    "missing_simulated_rows": (_delete("simulated.rows"), "schema"),
    "missing_tip_margins": (_delete("tip_margins"), "schema"),
    "rows_as_string": (_set("simulated.rows", lambda v: ", ".join(v)), "schema"),
    "bool_as_string": (_set("rows_match", "yes"), "schema"),
    "status_as_float": (_set("predicted.status", 0.5), "schema"),
    "ragged_samples": (_set("tip_margins.samples.measured", lambda v: [v[0], v[0][:1]]), "schema"),
    "huge_file": (_huge, "too large"),
    "binary_garbage": (_write(bytes(range(256)) * 64), "not JSON"),
    "deep_nesting": (_write("[" * 100_000 + "]" * 100_000), "not JSON"),
    "folder_in_the_way": (_folder, "unreadable"),
}


@pytest.mark.parametrize("name", list(CORRUPTIONS))
def test_corrupted_case_is_recomputed(name, copy, caplog):
    out, clean_summary = copy
    corrupt, reason = CORRUPTIONS[name]
    target, other = out / "cases" / f"{KEYS[0]}.json", out / "cases" / f"{KEYS[1]}.json"
    corrupt(target, other)
    with caplog.at_level("WARNING", logger="mcdpr.validation"):
        summary = _run(out)
    err = "\n".join(r.getMessage() for r in caplog.records if r.name == "mcdpr.validation")
    assert _stable(summary) == _stable(clean_summary)
    assert summary["cache"]["loaded"] == 1 and summary["cache"]["recomputed"] == 1
    assert summary["cache"]["rejected"] == {reason: 1}
    lines = [ln for ln in err.splitlines() if ln.startswith("validation cache:") and "rejected" in ln]
    assert len(lines) == 1 and target.name in lines[0] and reason in lines[0], err
    if name != "folder_in_the_way":                       # recomputed and cached again
        assert campaign.check_cached(target, CASES[0])["name"] == CASES[0].name
    assert [p.name for p in (out / "cases").iterdir() if campaign.TMP_PATTERN.match(p.name)] == []


def test_clean_rerun_loads_every_case(copy):
    out, clean_summary = copy
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    summary = _run(out)
    assert _stable(summary) == _stable(clean_summary)
    assert summary["cache"] == {"loaded": 2, "recomputed": 0, "rejected": {}, "temp_files_removed": 0}
    assert {p: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")} == mtimes


def test_stale_temp_files_are_removed_and_nothing_else(copy):
    out, _ = copy
    (out / "plans").mkdir(exist_ok=True)
    old = time.time() - 2 * campaign.STALE_TMP_S

    def make(path: Path, age_s: float | None = old, folder: bool = False) -> Path:
        path.mkdir() if folder else path.write_text("partial")
        if age_s is not None:
            os.utime(path, (age_s, age_s))
        return path

    stale = [make(out / ".summary.json.k3j9_x0a.tmp"), make(out / ".onset_scatter.png.abcdefgh.tmp"),
             make(out / "cases" / f".{KEYS[0]}.json.a1b2c3d4.tmp"), make(out / "plans" / ".P1.json.zzzzzzzz.tmp")]
    kept = [make(out / ".report.md.abcdefgh.tmp", age_s=None),            # fresh: a live writer's
            make(out / "notes.json.abcdefgh.tmp"),                        # no leading dot
            make(out / ".summary.json.ABCDEFGH.tmp"),                     # mkstemp never writes capitals
            make(out / ".hidden.tmp"), make(out / "cases" / "keep.txt"),
            make(out / ".dir.abcdefgh.tmp", folder=True)]
    link = out / ".link.abcdefgh.tmp"
    link.symlink_to(out / "notes.json.abcdefgh.tmp")
    os.utime(link, (old, old), follow_symlinks=False)
    summary = _run(out)
    assert summary["cache"]["temp_files_removed"] == len(stale)
    assert not any(p.exists() for p in stale)
    assert all(p.exists() for p in kept) and link.is_symlink()


def test_outputs_go_through_a_temporary_file_and_a_rename(copy, monkeypatch):
    out, _ = copy
    renames = []
    real_replace = os.replace

    def spy(src, dst, *a, **k):
        renames.append((Path(src), Path(dst)))
        return real_replace(src, dst, *a, **k)
    monkeypatch.setattr(os, "replace", spy)
    for p in out.iterdir():                    # everything the report writes must come back through a rename
        if p.is_file():
            p.unlink()
    _run(out)
    written = {p.name for p in out.iterdir() if p.is_file()}
    assert {"summary.json", "report.md", "onset_scatter.png", "onset_error_hist.png"} <= written
    renamed = {dst.name for src, dst in renames if dst.parent == out}
    assert written <= renamed, written - renamed
    for src, dst in renames:
        assert src.parent == dst.parent and campaign.TMP_PATTERN.match(src.name), (src, dst)
    assert not any(campaign.TMP_PATTERN.match(p.name) for p in out.iterdir())


def test_failed_figure_write_keeps_the_old_figure(copy, monkeypatch):
    out, _ = copy
    import matplotlib.figure
    before = (out / "onset_scatter.png").read_bytes()

    def broken(self, f, *a, **k):              # a kill mid-write: some bytes out, then gone
        f.write(b"\x89PNG partial")
        raise KeyboardInterrupt
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    with pytest.raises(KeyboardInterrupt):
        _run(out)
    assert (out / "onset_scatter.png").read_bytes() == before
    assert not any(campaign.TMP_PATTERN.match(p.name) for p in out.iterdir())


def test_failed_report_write_keeps_the_old_report(copy, monkeypatch):
    out, _ = copy
    before = (out / "report.md").read_bytes()
    real_replace = os.replace

    def broken(src, dst, *a, **k):
        if Path(dst).name == "report.md":
            raise OSError("disk full")
        return real_replace(src, dst, *a, **k)
    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError, match="disk full"):
        _run(out)
    assert (out / "report.md").read_bytes() == before
    assert not any(campaign.TMP_PATTERN.match(p.name) for p in out.iterdir())
