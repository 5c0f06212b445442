"""Sliding events of friction-held bases, from the measured base positions (issue 13).

A base held by friction (``mjcf.PhysicsOptions.base_hold``; the run's ``names["base_hold"]``)
slides when its x position leaves where it is meant to be: a passive base where it was held
(``rho_ref``, its fixed rho), the active base its commanded position ``rho_ref(t)``. The event:

================  ==========  =================================================================
cause             subject     condition
================  ==========  =================================================================
sliding           base        |rho - rho_ref| > ``displacement_m`` for ``persistence_s``
                              (``events.Thresholds``). An active base on wheels also needs its
                              traction at the limit mu_f N (``traction_limited``) at some step
                              between the onset and the event: a base only lagging behind its
                              command (drive force limit) is not sliding. ``onset``: when the
                              slip speed s (rho_dot - rho_dot_ref), s the direction's sign, rose
                              through ``departure_speed`` (after ``persistence_s`` below it)
                              before the displacement last passed ``departure_m`` on its way to
                              the event, interpolated within that step. ``detail`` starts with the crossed no-slip row
                              (``analytic.statics.sliding_row_name``, e.g. "mb1 slide +x").
================  ==========  =================================================================

Why those levels (``SlidingThresholds``): a friction-held base creeps about 0.04 um in 2 s at
90 % of mu_f N and 1 um at 97 % (``tests/mjcf/test_friction.py``; elliptic cone, impratio 100),
and settles a few um when its cables load it at the start: 1 mm is far above that and above the
drive's tracking error at rest, 10 um twice the settling. The slip speed of a base pulled past
mu_f N reaches 1e-5 m/s within 0.02 % of mu_f N, while it holds (at 97 %) at 3e-7 m/s. Why the
two stages: once slipping, a base's contacts chatter (its summed normal force swings by tens of
per cent from step to step on the elliptic cone, its slip speed with them), so the speed alone
can dip under the level long after the onset; the displacement grows steadily and bounds where
to look. The chatter is MuJoCo's sliding soft contact, not the statics: before the onset the
measured N and H match the analysis to 1e-5 of the weight (``tests/sim/test_sliding.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdpr_sim.analytic.statics import sliding_row_name
from mcdpr_sim.sim.events import Cause, Event, Thresholds, persistent_runs


@dataclass(frozen=True)
class SlidingThresholds:
    """displacement_m : 1 mm from where the base is meant to be, the event (module doc);
    departure_m : 10 um, the displacement from which the onset is looked for (module doc);
    departure_speed : 1e-5 m/s, the slip speed that marks the onset (module doc)."""

    displacement_m: float = 1e-3
    departure_m: float = 1e-5
    departure_speed: float = 1e-5


DEFAULT_SLIDING = SlidingThresholds()


def _departure(t: np.ndarray, disp: np.ndarray, speed: np.ndarray, sl: SlidingThresholds, s: int,
               gap: int) -> float:
    """Onset (s) of the slip that reached the event at step s (module doc): back from s to where the
    displacement ``disp`` (N,) last passed departure_m, then back to the last run of ``gap`` steps
    with ``speed`` (N,) at most departure_speed (shorter dips are the chatter), and to where the
    speed rose through that level after it, linear within that step."""
    i = s
    while i > 0 and disp[i - 1] > sl.departure_m:
        i -= 1
    level = sl.departure_speed
    while i > 0 and (speed[max(i - gap, 0):i] > level).any():
        i -= 1
    while i < s and speed[i] <= level:
        i += 1
    if i == 0 or speed[i] <= level:
        return float(t[i])
    x0, x1 = float(speed[i - 1]), float(speed[i])
    return float(t[i - 1] + (level - x0) / (x1 - x0) * (t[i] - t[i - 1]))


def sliding_events(log: dict, names: dict, dt: float, thresholds: Thresholds,
                   sliding: SlidingThresholds = DEFAULT_SLIDING) -> list[Event]:
    """Sliding events (module doc) of a run's arrays; [] when no base is held by friction.

    log : ``time`` (N,) s, ``point`` (N,), ``rho``/``rho_ref`` (N, p) m, ``rho_dot``/``rho_dot_ref``
        (N, p) m/s, ``traction_limited`` (N, p) bool, ``drive_force``/``traction_limit`` (N, p) N.
    names : ``bases`` (p,), ``base_hold`` (p,) ("rigid" / "friction"), ``base_active`` (p,) bool.
    """
    holds = names.get("base_hold")
    if not holds or "friction" not in holds:
        return []
    t, point = np.asarray(log["time"]), np.asarray(log["point"])
    N = len(t)
    if N == 0:
        return []
    n_on = max(int(round(thresholds.persistence_s / dt)), 2)
    n_off = max(int(round(thresholds.release_s / dt)), 1)
    d = np.asarray(log["rho"]) - np.asarray(log["rho_ref"])
    v = np.asarray(log["rho_dot"]) - np.asarray(log["rho_dot_ref"])
    limited = np.asarray(log["traction_limited"], bool)
    out = []
    for j, base in enumerate(names["bases"]):
        if holds[j] != "friction":
            continue
        active = bool(names["base_active"][j])
        for sign, direction in ((1.0, "+x"), (-1.0, "-x")):
            cond = sign * d[:, j] > sliding.displacement_m
            for s, e in persistent_runs(cond, n_on, n_off):
                stop = N if e is None else e
                onset = _departure(t, sign * d[:, j], sign * v[:, j], sliding, s, n_on)
                k0 = int(np.searchsorted(t, onset))
                if active and not limited[max(k0 - 1, 0):s + 1, j].any():
                    continue                          # lagging its command, not slipping
                far = float(np.abs(d[s:stop, j]).max())
                detail = (f"{sliding_row_name(base, direction)}: the base left its "
                          f"{'commanded position' if active else 'hold'} by more than "
                          f"{sliding.displacement_m:g} m toward {direction} (at most {far:.4g} m)")
                out.append(Event(Cause.SLIDING, base, float(t[s]), int(s), int(point[s]), onset,
                                 None if e is None else float(t[e]), detail))
    return out
