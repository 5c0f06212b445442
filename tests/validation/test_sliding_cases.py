"""Static boundary cases through sliding facets (issue 13): friction-held bases in MuJoCo against
the analytic sliding rows, in classic mode (the base physically slides: a measured displacement)
and tipping mode (the distribution reports the facet)."""

import numpy as np

from mcdpr_sim.validation.cases import sample_static_cases
from mcdpr_sim.validation.static import kind_of, run_static_case
from mcdpr_sim.validation.tolerances import TOL


def test_classic_sliding_cases_slide_at_the_predicted_boundary_with_base_and_direction():
    """light_bases_friction (mu_f 0.2) and wide_bases_friction (0.5): cases whose first predicted
    facet is a sliding row slide in MuJoCo within TOL.onset_rel (1 %; measured 0.1-0.25 %) of s*,
    the base and direction named, never before 0.9 s*."""
    seen = set()
    for robot, seed in (("light_bases_friction", 77), ("wide_bases_friction", 77)):
        for case in sample_static_cases(robot, "classic", seed, 3, 3):
            r = run_static_case(case)
            rows = r["predicted"]["rows"]
            if [kind_of(x) for x in rows] != ["sliding"]:
                continue
            assert r["simulated"]["cause"] == "sliding" and r["simulated"]["rows"] == rows, (rows, r["simulated"])
            assert abs(r["onset_error_rel"]) <= TOL.onset_rel, r["onset_error_rel"]
            assert r["onset_error_rel"] > -0.1
            seen.add((robot, rows[0]))
    assert len(seen) >= 3, seen          # both robots, both directions among them


def test_tipping_mode_reports_the_sliding_facet():
    hits = 0
    for case in sample_static_cases("light_bases_friction", "tipping", 77, 3, 3):
        r = run_static_case(case)
        if "sliding" in r["predicted"]["kinds"]:
            assert set(r["predicted"]["rows"]) <= set(r["simulated"]["rows"])
            assert abs(r["onset_error_rel"]) <= TOL.onset_rel
            hits += 1
    assert hits >= 2
    assert np.isfinite(TOL.onset_rel)
