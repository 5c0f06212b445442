"""Extra case kinds for the campaign engine (``campaign.run_cases``): model-mismatch and design cases.

``campaign.run_cases`` knows two kinds (``"static"``, ``"trajectory"``): ``campaign.run_case``
dispatches on ``case.kind`` and ``campaign.check_result`` checks a result against that kind's
schema and case class. The study (``study``) and the sweep (``sweep``) add their own kinds with
``register(CaseKind(...))``; ``install`` then routes those kinds through the engine's two entry
points (run and check), every other kind untouched, so a study runs on whatever engine
``run_cases`` is (a process pool, a Dask cluster) with its cache, its restart and its checks.

``install``: when ``campaign`` has a registry (``campaign.register_kind``, added while this was
written), the kinds are handed to it (and ``campaign.rebuild_case``, so ``merge_campaign``, knows
them too). With an engine without one, ``install`` wraps ``campaign.run_case`` and
``campaign.check_result`` in place instead (the engine looks both up as module globals at call
time). Either way it runs when this module is imported, and importing ``study`` or ``sweep`` imports
it: a worker process that unpickles a case of these kinds imports its module first, so the kind is
known before the case runs, whether the worker was forked or spawned.

The case key (``cases.case_key``) hashes a case's fields, its robot file and the static code version
(``cases.code_version``: the analytic, simulation and case-runner modules); it does not hash this
package's study or sweep modules, so their cases carry ``code`` (``source_digest`` of the modules
that compute their results): a changed study module gives new keys.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class CaseKind:
    """One case kind: its name (``case.kind``), case class, runner ``run(case) -> dict`` and the check
    ``check(result, case, key) -> result`` (raises ``campaign.Rejected``)."""

    kind: str
    cls: type
    run: Callable
    check: Callable


KINDS: dict[str, CaseKind] = {}


def register(kind: CaseKind) -> None:
    """Add ``kind`` (replacing one of the same name) and make the engine route it (``install``)."""
    KINDS[kind.kind] = kind
    install()


def install() -> None:
    """Route the registered kinds through ``campaign.run_case`` / ``campaign.check_result`` (module doc)."""
    from . import campaign
    reg = getattr(campaign, "register_kind", None)
    if reg is not None:                      # the engine has its own registry: use it
        for k in KINDS.values():
            reg(k.kind, k.cls, k.run, k.check)
        return
    if getattr(campaign.run_case, "_extra_kinds", False):
        return
    base_run, base_check = campaign.run_case, campaign.check_result

    def run_case(case) -> dict:
        k = KINDS.get(getattr(case, "kind", None))
        return k.run(case) if k is not None else base_run(case)

    def check_result(r, case, key: str) -> dict:
        k = KINDS.get(getattr(case, "kind", None))
        return k.check(r, case, key) if k is not None else base_check(r, case, key)

    run_case._extra_kinds = check_result._extra_kinds = True            # type: ignore[attr-defined]
    run_case.__doc__, check_result.__doc__ = base_run.__doc__, base_check.__doc__
    campaign.run_case, campaign.check_result = run_case, check_result


def source_digest(*relative_paths: str) -> str:
    """SHA-256 (first 16 hex) of these source files (paths relative to the repository root)."""
    h = hashlib.sha256()
    for rel in relative_paths:
        p = _ROOT / rel
        h.update(rel.encode())
        h.update(p.read_bytes() if p.is_file() else b"")
    return h.hexdigest()[:16]


def check_common(r, case, key: str, schema: dict) -> dict:
    """The engine's generic checks of a result (``campaign.check_result``'s order): an object, not a
    crash record, ``schema``, the key, name and kind, and ``r["case"]`` rebuilds ``case``."""
    from .campaign import Rejected, _short, check_schema
    from .cases import case_key
    if not isinstance(r, dict):
        raise Rejected("not an object", f"a JSON {type(r).__name__}")
    if "error" in r:
        raise Rejected("cached error", f"the case crashed last time ({_short(r['error'])}): retried")
    check_schema(r, schema)
    if r["key"] != key:
        raise Rejected("key mismatch", f"key {_short(r['key'])} stored under {key}")
    if r["name"] != case.name or r["kind"] != case.kind:
        raise Rejected("case mismatch", f"holds {r['kind']} {r['name']!r}, not {case.kind} {case.name!r}")
    try:
        rebuilt = type(case)(**{k: tuple(v) if isinstance(v, list) else v for k, v in r["case"].items()})
    except TypeError as exc:
        raise Rejected("case mismatch", f"case fields: {exc}") from None
    if rebuilt != case or case_key(rebuilt) != key:
        raise Rejected("case mismatch", "its case inputs are not this case's")
    return r


install()
