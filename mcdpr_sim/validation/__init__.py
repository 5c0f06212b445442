"""Validation: analytic capacity margins (AWS, tipping) against simulated slack, saturation and tipping.

Modules (one concept each): ``cases`` (what is simulated, seeded, hashed),
``static`` (boundary along a wrench ray: prediction, simulation, comparison),
``trajectory`` (planner plans run closed loop), ``twist`` (twist ramps: the ATS exit vs
winch speed saturation, elastic cables), ``margins`` (measured vs analytic
tipping and tension margins), ``tolerances`` (what agreement means, with reasons),
``campaign`` (parallel, cached, restartable runs), ``report`` (summary, report.md,
figures), ``engine`` (where the cases run: in process or on Dask), ``base_dynamics`` (foot forces
against the dynamic statics), ``study`` / ``sweep`` (model-mismatch studies, design sweeps; their
command line in ``commands``). Entry points: ``run_campaign(out_dir, quick=False, workers=None,
progress=True, scheduler=None, shard=None) -> dict`` and ``python -m mcdpr_sim.validation``.
"""

__all__ = ["run_campaign"]


def __getattr__(name):          # run_campaign imported on first use: the package stays light to import
    if name == "run_campaign":
        from .campaign import run_campaign
        return run_campaign
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
