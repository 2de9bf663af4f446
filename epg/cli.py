"""The ``epg`` command line: one parser composed from the ``add_commands(sub)`` each package offers.

Exit codes (owned here, for every command): 0 done; 2 bad arguments or parameters, with a message naming the
field; 3 solver failure (the partial data written); 130 interrupted (SIGTERM or Ctrl-C; finished work kept).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from epg import __version__
from epg.demo import add_commands as add_demo_commands
from monitor.cli import add_commands as add_monitor_commands
from monitor.ingest.cli import add_commands as add_ingest_commands
from monitor.store.cli import add_commands as add_store_commands
from service.cli import add_commands as add_service_commands
from sim.cli import add_commands as add_sim_commands
from sim.params import ParameterError, SolverFailure

EXIT_USAGE = 2
EXIT_SOLVER = 3
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="epg", description="Regime monitoring of motor-driven planetary gearboxes.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    add_sim_commands(sub)
    add_monitor_commands(sub)
    add_ingest_commands(sub)
    add_store_commands(sub)
    add_service_commands(sub)
    add_demo_commands(sub)
    return parser


def _terminate(signum, frame) -> None:
    raise KeyboardInterrupt  # SIGTERM ends a run like Ctrl-C: workers stopped, finished work kept


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        return args.func(args)
    except ParameterError as exc:
        print(f"epg {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SolverFailure as exc:
        print(f"epg {args.command}: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    except KeyboardInterrupt:
        print("epg: interrupted; finished work is kept, rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
