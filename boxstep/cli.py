"""`boxstep`: the one command-line entry point.

Each sub-command lives next to the code it drives (`boxstep_brax.cli`, `planners.cli`, ...): a module with
`add_parser(subparsers)` and `run(args) -> int`. Modules are imported only when their command runs, so
`boxstep --help` is quick and a broken optional layer cannot break the others.

User errors (`BoxstepError`) print one line and exit 2; `--debug` shows the traceback instead. A SIGTERM (`kill`,
`timeout`, a scheduler) is a Ctrl-C: the command stops as it would on one (a training run saves its last epoch,
a reproduce waits while its worker processes do) and exits 130.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading

# (command, module, one-line help)
COMMANDS = [
    ("info", "boxstep_brax.cli", "print the task spec and the model summary"),
    ("plan", "planners.cli", "plan the box motion with CMGMP, or check a plan file"),
    ("train", "train.cli", "train a guided or unguided APG policy"),
    ("eval", "eval.cli", "evaluate a trained policy from its checkpoint"),
    ("reproduce", "eval.reproduce", "plan, train, evaluate: Table 3 and Figures 2-4"),
]


def _available():
  for name, module, help_ in COMMANDS:
    try:
      spec = importlib.util.find_spec(module)
    except ModuleNotFoundError:
      spec = None
    if spec is not None:
      yield name, module, help_


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
  """The parser; the arguments of `command` (if given) are added by its module."""
  parser = argparse.ArgumentParser(prog="boxstep", description=__doc__.splitlines()[0])
  parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
  sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
  for name, module, help_ in _available():
    p = sub.add_parser(name, help=help_, description=help_)
    p.set_defaults(_module=module)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show tracebacks of errors")
    if name == command:
      importlib.import_module(module).add_arguments(p)
  return parser


def main(argv: list[str] | None = None) -> int:
  os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
  _escape_unencodable_stdout()
  argv = sys.argv[1:] if argv is None else argv
  names = [name for name, _, _ in COMMANDS]
  command = next((a for a in argv if a in names), None)
  args = build_parser(command).parse_args(argv)
  module = importlib.import_module(args._module)
  from boxstep_brax.errors import BoxstepError
  try:
    with _sigterm_as_ctrl_c():
      return int(module.run(args) or 0)
  except BoxstepError as e:
    if args.debug:
      raise
    print(f"boxstep {args.command}: error: {e}", file=sys.stderr)
    return 2
  except KeyboardInterrupt as e:
    # A bare KeyboardInterrupt (a second Ctrl-C in the middle of an epoch) has an empty message.
    print(f"boxstep {args.command}: {str(e) or 'interrupted'}", file=sys.stderr)
    return 130


def _escape_unencodable_stdout() -> None:
  """A "±" in Table 3's printout must not crash `boxstep reproduce` at its end where the locale is ASCII or
  Latin-1: stdout escapes what it cannot encode, as stderr already does."""
  reconfigure = getattr(sys.stdout, "reconfigure", None)  # pytest's captured streams have none
  if reconfigure is not None:
    reconfigure(errors="backslashreplace")


@contextlib.contextmanager
def _sigterm_as_ctrl_c():
  """SIGTERM raises KeyboardInterrupt while the command runs (train.trainer's own handler defers it to the end of
  an epoch while it trains). Only the main thread can take signals: elsewhere nothing changes."""
  if threading.current_thread() is not threading.main_thread():
    yield
    return
  previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
  try:
    yield
  finally:
    signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
  sys.exit(main())
