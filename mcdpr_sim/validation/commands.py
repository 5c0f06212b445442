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


def _add(sub, name: str, fn, help: str, description: str, metavar: str, example: str, out: Path,
         what: str, quick: str) -> argparse.ArgumentParser:
    """One of the two subcommands: FILE, --out, --workers, --scheduler, --quick."""
    p = sub.add_parser(name, help=help, description=description)
    p.add_argument(name, metavar=metavar, help=f"{name} file (e.g. {example})")
    p.add_argument("--out", default=str(out), help=f"output folder (default {out.as_posix()})")
    p.add_argument("--workers", type=count, help="processes, a whole number >= 1 (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help=f"run the {what} on the Dask cluster at ADDRESS "
                                                        "(default: a LocalCluster of --workers processes)")
    p.add_argument("--quick", action="store_true", help=quick)
    p.set_defaults(fn=fn)
    return p


def add_study_parser(sub) -> argparse.ArgumentParser:
    """Add the ``study`` subcommand to an argparse subparsers object (handler: ``study.cmd_study``)."""
    return _add(sub, "study", _run_study, "model-mismatch study: event probability against the predicted margin",
                "Nominal analysis vs perturbed simulated robots (distributions in STUDY.toml, seeded); calibration "
                "curves and the margin for a risk under OUT.", "STUDY.toml", "scenarios/studies/default.toml",
                STUDY_OUT, "cases", f"at most {QUICK_DRAWS} draws per robot (smoke run)")


def add_sweep_parser(sub) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse subparsers object (handler: ``sweep.cmd_sweep``)."""
    return _add(sub, "sweep", _run_sweep, "design sweep: planner and simulation per robot design, table and plots",
                "Grid or Latin-hypercube sweep over robot parameters (SWEEP.toml); per design t1_min, t2_min, best "
                "f2 and the events of the simulated plan, under OUT.", "SWEEP.toml", "scenarios/sweeps/default.toml",
                SWEEP_OUT, "designs", "quick planner grid and at most 2 designs (smoke run)")


def run_alone(add_parser, name: str, argv=None) -> int:
    """``python -m mcdpr_sim.validation.<name> FILE``: the subcommand alone (one-line errors, exit 2)."""
    import sys

    from mcdpr_sim.robot.errors import InputError

    ap = argparse.ArgumentParser(prog="mcdpr")
    add_parser(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args([name, *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.fn(args)
    except InputError as exc:
        print(f"mcdpr: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
