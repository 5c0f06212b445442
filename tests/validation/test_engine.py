"""The campaign engine (``validation.engine``, ``campaign.run_cases``): Dask and the shared cache.

One small static campaign (1 configuration x 3 directions in each of ten groups: 30 cases of
~0.1 s each, no plans) run in several ways, each compared with one single-process run (the
``reference``, no Dask): on a real 2-worker ``LocalCluster``; interrupted by Ctrl-C (SIGINT to
the process group, as a terminal sends it) and rerun; twice at once in one folder; as two shards
and a merge. Then the claims themselves and the command line's bad input (one line, exit 2,
nothing started). Results are compared as JSON text without ``wall_s`` (a measured time),
since NaN != NaN in a dict comparison.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from mcdpr_sim.cli import main
from mcdpr_sim.validation import campaign, engine
from mcdpr_sim.validation.cases import case_key

SIZE = campaign.Size(1, 3, True, (), ())
#: Ten groups: four robots, both modes, ideal and elastic cables (fixed here: cases.GROUPS grows).
GROUPS = (("planar_fastkit", "tipping"), ("tension_floor", "tipping"), ("light_bases", "tipping"),
          ("light_bases", "classic"), ("asymmetric", "tipping"), ("asymmetric", "classic"),
          ("planar_fastkit", "tipping", "elastic"), ("tension_floor", "tipping", "elastic"),
          ("light_bases", "tipping", "elastic"), ("asymmetric", "tipping", "elastic"))
CASES = campaign.static_cases(SIZE, groups=GROUPS)
ENV = {**os.environ, "MPLBACKEND": "Agg"}

#: A campaign in a subprocess: argv out, workers, [i/n shard], [scheduler]; prints its stats as JSON
#: (and the results: the last line), exit 130 on KeyboardInterrupt.
SCRIPT = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from mcdpr_sim.validation import campaign

    GROUPS = %r

    if __name__ == "__main__":                      # LocalCluster workers are spawned: they import this file
        out, workers, shard, scheduler = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
        shard = campaign.parse_shard(shard) if shard != "-" else None
        scheduler = None if scheduler == "-" else scheduler
        cases = campaign.static_cases(campaign.Size(1, 3, True, (), ()), groups=GROUPS)
        stats = campaign.CacheStats()
        try:
            if shard is not None:
                s = campaign.run_campaign(out, workers=workers, progress=False, size=campaign.Size(1, 3, True, (), ()),
                                          groups=GROUPS, shard=shard)
                print(json.dumps(s))
            else:
                res = campaign.run_cases(cases, out / "cases", workers, False, stats, scheduler=scheduler)
                print(json.dumps({"stats": stats.as_dict(), "results": res}, allow_nan=True))
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(130)
""")


def _text(r: dict) -> str:
    """A result without its measured time and its key (which hashes the code: see ``fresh_keys``)."""
    return json.dumps({k: v for k, v in r.items() if k not in ("wall_s", "key")}, sort_keys=True, allow_nan=True)


def _stable(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("runtime_s", "cache", "engine")}


def _files(out: Path) -> dict[str, str]:
    """{case name: result} of every cached case under out."""
    return {r["name"]: _text(r) for r in (json.loads(p.read_text()) for p in (out / "cases").glob("*.json"))}


@pytest.fixture(autouse=True)
def fresh_keys():
    """Each test hashes the source anew (``cases.code_version`` is cached per process): the keys of
    this process then match those of the processes it starts, even in a tree being edited."""
    from mcdpr_sim.validation import cases
    cases.code_version.cache_clear()


def _spawn(tmp_path: Path, out: Path, workers: int, shard: str = "-", scheduler: str = "-") -> subprocess.Popen:
    script = tmp_path / "campaign_script.py"
    if not script.exists():
        script.write_text(SCRIPT % (GROUPS,))
    return subprocess.Popen([sys.executable, str(script), str(out), str(workers), shard, scheduler],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            start_new_session=True)


def _finish(p: subprocess.Popen, timeout: float = 120) -> dict:
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, err[-3000:]
    return json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The single-process run (no Dask): its folder and summary."""
    out = tmp_path_factory.mktemp("reference")
    summary = campaign.run_campaign(out, workers=1, progress=False, size=SIZE, groups=GROUPS)
    assert summary["static"]["cases"] == len(CASES) == 30
    assert summary["cache"] == {"loaded": 0, "recomputed": 30, "rejected": {}, "temp_files_removed": 0}
    return out, summary


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 worker processes started by the test (its address: ``--scheduler``)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=40) as c:
        yield c.scheduler_address


def test_local_cluster_gives_the_single_process_results(reference, tmp_path, monkeypatch):
    """(a) A 2-worker LocalCluster (the default for workers > 1) gives the same case files and the
    same summary, case by case; no case runs in this process (run_case here would fail)."""
    ref_out, ref_summary = reference

    def not_here(case):
        raise AssertionError("a case ran in the client process, not on a worker")

    monkeypatch.setattr(campaign, "run_case", not_here)
    summary = campaign.run_campaign(tmp_path, workers=2, progress=False, size=SIZE, groups=GROUPS)
    assert summary["engine"]["workers"] == 2 and not summary.get("errors")
    assert _files(tmp_path) == _files(ref_out)
    assert _stable(summary) == _stable(ref_summary)
    assert not list((tmp_path / "cases").glob("*.claim"))       # every claim released


def test_ctrl_c_keeps_finished_cases_and_a_rerun_loads_them(reference, tmp_path):
    """(b) SIGINT to the process group (Ctrl-C) after a few cases: exit 130 within seconds, no
    worker traceback; the rerun loads every finished case (files untouched) and computes the rest."""
    p = _spawn(tmp_path, tmp_path, workers=2)
    deadline = time.monotonic() + 90
    while len(list((tmp_path / "cases").glob("*.json"))) < 3:
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.01)
    os.killpg(p.pid, signal.SIGINT)
    t0 = time.monotonic()
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130 and out.strip() == "interrupted", (out, err)
    assert time.monotonic() - t0 < 20 and "Traceback" not in err, err
    kept = {f: f.stat().st_mtime_ns for f in (tmp_path / "cases").glob("*.json")}
    assert 3 <= len(kept) < len(CASES)                          # stopped mid-run
    stats = campaign.CacheStats()
    results = campaign.run_cases(CASES, tmp_path / "cases", workers=1, progress=False, stats=stats)
    assert stats.loaded == len(kept) and stats.as_dict()["recomputed"] == len(CASES) - len(kept)
    assert {f: f.stat().st_mtime_ns for f in kept} == kept      # loaded, not rewritten
    ref = _files(reference[0])
    assert [_text(r) for r in results] == [ref[c.name] for c in CASES]
    assert not list((tmp_path / "cases").glob("*.claim"))


def test_two_campaigns_in_one_folder_compute_each_case_once(reference, tmp_path, cluster):
    """(c) Two campaigns at once on one folder: one on the cluster at ``scheduler``, one in its own
    process. Each case is computed once: both return the very same result for it, wall_s (the
    measured time of the one run) included, and their computed counts add up to the case count."""
    assert engine.check_scheduler(cluster) == 2                # what --scheduler checks first
    a = _spawn(tmp_path, tmp_path, workers=2, scheduler=cluster)
    b = _spawn(tmp_path, tmp_path, workers=1)
    ra, rb = _finish(a), _finish(b)
    computed = [r["stats"]["recomputed"] - r["stats"].get("waited", 0) for r in (ra, rb)]
    for x, y in zip(ra["results"], rb["results"]):
        assert json.dumps(x, allow_nan=True) == json.dumps(y, allow_nan=True)      # wall_s too: one run
    assert sum(computed) == len(CASES), (ra["stats"], rb["stats"])
    assert _files(tmp_path) == _files(reference[0])
    assert not list((tmp_path / "cases").glob("*.claim"))


def test_shards_then_merge_give_the_single_run_report(reference, tmp_path, capsys):
    """(d) Shards 0/2 and 1/2 in two processes at once, then ``mcdpr validate --merge``: the
    reference's summary. A merge with a case missing is refused in one line naming the shard to
    run. (The merge runs as a command, in a fresh process, as it would after a batch job.)"""
    ref_summary = reference[1]
    p = [_spawn(tmp_path, tmp_path, workers=1, shard=f"{i}/2") for i in (0, 1)]
    done = [_finish(x) for x in p]
    assert [d["cases"] for d in done] == [15, 15] and all(d["of"] == 30 for d in done)
    assert not (tmp_path / "summary.json").exists()           # a shard writes no report

    def merge() -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "mcdpr_sim.cli", "validate", "--merge", "--json", "--out",
                               str(tmp_path)], capture_output=True, text=True, env=ENV, timeout=120, check=False)

    res = merge()
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert _stable(summary) == _stable(ref_summary)
    assert json.loads((tmp_path / "summary.json").read_text())["static"] == ref_summary["static"]
    assert (tmp_path / "report.md").read_text().startswith("# Validation")
    assert summary["engine"]["merged_shards"] == 2 and summary["cache"]["loaded"] == 30

    (tmp_path / "cases" / f"{case_key(CASES[3])}.json").unlink()    # index 3: shard 1/2
    rc, err = _cli(["validate", "--merge", "--out", tmp_path], capsys)
    assert rc == 2 and len(err) == 1, err
    assert "1 of 30 cases" in err[0] and "--shard 1/2" in err[0], err


# --------------------------------------------------------------------------- claims


def test_claims_live_stale_and_released(tmp_path):
    """A live claim (this host, a running process) is respected; a dead process's, an hour-old one,
    or an unreadable one older than CLAIM_WRITE_S is taken over; release removes only one's own."""
    path = tmp_path / "abc.json"
    cp = tmp_path / "abc.claim"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        import psutil
        live = {"host": socket.gethostname(), "pid": sleeper.pid,
                "started": psutil.Process(sleeper.pid).create_time(), "time": time.time()}
        cp.write_text(json.dumps(live))
        assert campaign.try_claim(path) == live                  # held: not ours
        campaign.release_claim(path)
        assert cp.exists()                                       # not ours to release
        cp.write_text(json.dumps({**live, "campaign": "run-1"}))
        assert campaign.try_claim(path, "run-2") is not None     # another campaign's
        assert campaign.try_claim(path, "run-1") is None         # its own, from a task's earlier try
        cp.write_text(json.dumps(live))
    finally:
        sleeper.kill()
        sleeper.wait()
    assert campaign.try_claim(path) is None                      # its process is gone: taken over
    assert json.loads(cp.read_text())["pid"] == os.getpid()
    campaign.release_claim(path)
    assert not cp.exists()

    other_host = {"host": "elsewhere", "pid": 1, "started": 0.0, "time": time.time()}
    cp.write_text(json.dumps(other_host))
    assert campaign.try_claim(path) == other_host                # another host: only age can tell
    old = time.time() - campaign.STALE_CLAIM_S - 1
    os.utime(cp, (old, old))
    assert campaign.try_claim(path) is None                      # an hour old: stale
    campaign.release_claim(path)

    cp.write_text("")                                            # a writer killed mid-write
    assert campaign.try_claim(path) == {}                        # ... a moment ago: still its claim
    old = time.time() - campaign.CLAIM_WRITE_S - 1
    os.utime(cp, (old, old))
    assert campaign.clean_stale_claims(tmp_path) == [cp] and not cp.exists()


def test_a_case_claimed_elsewhere_is_waited_for_not_run(tmp_path, monkeypatch):
    """A case another live campaign holds is not run here: run_cases polls the cache, loads the
    file when it appears, and counts it as waited."""
    cases = CASES[:3]
    keys = [case_key(c) for c in cases]
    (tmp_path / "cases").mkdir()
    held = tmp_path / "cases" / f"{keys[1]}.json"
    import psutil
    me_not = {"host": socket.gethostname(), "pid": 1, "started": psutil.Process(1).create_time(), "time": time.time()}
    (tmp_path / "cases" / f"{keys[1]}.claim").write_text(json.dumps(me_not))
    ran = []
    real = campaign.run_case

    def counted(c):
        if threading.current_thread() is not threading.main_thread():    # the test plays the other campaign
            ran.append(c.name)
        return real(c)

    monkeypatch.setattr(campaign, "run_case", counted)
    monkeypatch.setattr(campaign, "CLAIM_POLL_S", 0.05)
    stats = campaign.CacheStats()
    box = {}
    t = threading.Thread(target=lambda: box.update(r=campaign.run_cases(cases, tmp_path / "cases", workers=1,
                                                                        progress=False, stats=stats)))
    t.start()
    deadline = time.monotonic() + 30
    while len(ran) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)
    assert ran == [cases[0].name, cases[2].name] and t.is_alive()        # waiting for the claimed one
    campaign._compute(cases[1], held)                          # "the other campaign" finishes it
    (tmp_path / "cases" / f"{keys[1]}.claim").unlink()
    t.join(30)
    assert not t.is_alive() and ran == [cases[0].name, cases[2].name]
    assert stats.as_dict()["waited"] == 1 and box["r"][1]["name"] == cases[1].name


# --------------------------------------------------------------------------- bad input


def _cli(argv, capsys) -> tuple[int, list[str]]:
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    return rc, err


@pytest.fixture
def no_campaign(monkeypatch):
    from mcdpr_sim import validation

    def refuse(*a, **k):
        raise AssertionError("the campaign started before the input was refused")

    for mod, name in ((validation, "run_campaign"), (campaign, "run_campaign"), (campaign, "merge_campaign")):
        monkeypatch.setattr(mod, name, refuse)


@pytest.mark.parametrize("argv,needles", [
    (["--shard", "3/2"], ["--shard '3/2'", "0 <= I < N"]),
    (["--shard", "0/0"], ["--shard '0/0'"]),
    (["--shard", "a/b"], ["--shard 'a/b'"]),
    (["--shard=-1/2"], ["--shard '-1/2'"]),
    (["--shard", "-1/2"], ["--shard=-1/2"]),                   # argparse reads -1/2 as an option: says how
    (["--shard", "1"], ["--shard '1'"]),
    (["--merge", "--shard", "0/2"], ["--merge", "drop --shard"]),
], ids=["3/2", "0/0", "a/b", "-1/2", "-1/2-as-option", "no-slash", "merge-and-shard"])
def test_bad_shard_is_one_line_and_starts_nothing(argv, needles, tmp_path, capsys, no_campaign):
    rc, err = _cli(["validate", "--out", tmp_path / "v", *argv], capsys)
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0], err
    assert all(n in err[0] for n in needles), err
    assert not (tmp_path / "v").exists()


def test_unreachable_scheduler_is_one_line_and_starts_nothing(tmp_path, capsys, no_campaign, monkeypatch):
    with socket.socket() as s:                               # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)     # 10 s, shortened: the same message and exit
    t0 = time.monotonic()
    rc, err = _cli(["validate", "--out", tmp_path / "v", "--scheduler", address], capsys)
    assert rc == 2 and len(err) == 1, err
    assert address in err[0] and "dask scheduler" in err[0] and "omit --scheduler" in err[0], err
    assert time.monotonic() - t0 < 10 and not (tmp_path / "v").exists()


def test_bad_input_through_the_entry_point(tmp_path):
    """``python -m mcdpr_sim.cli``: a bad shard, as a user's shell gets it. (The unreachable scheduler's
    real 10 s wait is left to the in-process test above, at 1 s.)"""
    res = subprocess.run([sys.executable, "-m", "mcdpr_sim.cli", "validate", "--out", str(tmp_path / "v"),
                          "--shard", "3/2"], capture_output=True, text=True, env=ENV, timeout=60, cwd=tmp_path,
                         check=False)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith("mcdpr: error: --shard '3/2'"), res.stderr
    assert not (tmp_path / "v").exists() and not (tmp_path / "renders").exists()
