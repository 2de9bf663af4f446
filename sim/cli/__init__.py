"""The simulator's ``epg`` commands, by group: runs (simulate, wear), sweeps (bifurcate, regime-map,
compare-paper, calibrate), datasets (dataset); the flags they share in :mod:`sim.cli.options`.

Registered by :mod:`epg.cli`, which owns the parser, the exit codes and the error reporting: a
:class:`sim.params.ParameterError` is exit 2, a :class:`sim.params.SolverFailure` exit 3 (data kept)."""

from sim.cli import datasets, runs, sweeps


def add_commands(sub) -> None:
    """Register the simulator's subcommands on ``sub`` (an argparse subparsers action)."""
    runs.add_commands(sub)
    sweeps.add_commands(sub)
    datasets.add_commands(sub)
