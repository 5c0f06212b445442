"""The ``mcdpr study`` and ``mcdpr sweep`` subcommands' arguments, kept light: the command line
builds them on every call, and the study and sweep modules (with the engine behind them) are
imported only when one of them runs."""

from __future__ import annotations

import argparse
from pathlib import Path

STUDY_OUT = Path("renders") / "study"
SWEEP_OUT = Path("renders") / "sweep"
QUICK_DRAWS = 4                  # per robot, ``mcdpr study --quick``


def count(text: str) -> int:
    """A whole number >= 1 (argparse type)."""
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return v


def _run_study(args) -> int:
    from .study import cmd_study
    return cmd_study(args)


def _run_sweep(args) -> int:
    from .sweep import cmd_sweep
    return cmd_sweep(args)


def add_study_parser(sub) -> argparse.ArgumentParser:
    """Add the ``study`` subcommand to an argparse subparsers object (handler: ``study.cmd_study``)."""
    p = sub.add_parser("study", help="model-mismatch study: event probability against the predicted margin",
                       description="Nominal analysis vs perturbed simulated robots (distributions in STUDY.toml, "
                                   "seeded); calibration curves and the margin for a risk under OUT.")
    p.add_argument("study", metavar="STUDY.toml", help="study file (e.g. scenarios/studies/default.toml)")
    p.add_argument("--out", default=str(STUDY_OUT), help="output folder (default renders/study)")
    p.add_argument("--workers", type=count, help="processes, a whole number >= 1 (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the cases on the Dask cluster at ADDRESS "
                                                        "(default: a LocalCluster of --workers processes)")
    p.add_argument("--quick", action="store_true", help=f"at most {QUICK_DRAWS} draws per robot (smoke run)")
    p.set_defaults(fn=_run_study)
    return p


def add_sweep_parser(sub) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse subparsers object (handler: ``sweep.cmd_sweep``)."""
    p = sub.add_parser("sweep", help="design sweep: planner and simulation per robot design, table and plots",
                       description="Grid or Latin-hypercube sweep over robot parameters (SWEEP.toml); per design "
                                   "t1_min, t2_min, best f2 and the events of the simulated plan, under OUT.")
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (e.g. scenarios/sweeps/default.toml)")
    p.add_argument("--out", default=str(SWEEP_OUT), help="output folder (default renders/sweep)")
    p.add_argument("--workers", type=count, help="processes, a whole number >= 1 (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the designs on the Dask cluster at ADDRESS "
                                                        "(default: a LocalCluster of --workers processes)")
    p.add_argument("--quick", action="store_true", help="quick planner grid and at most 2 designs (smoke run)")
    p.set_defaults(fn=_run_sweep)
    return p
