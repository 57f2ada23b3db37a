"""The command line: ``mj-teleop run | analyze | identify | render | plot | sweep | paper``.

A thin layer (STYLE.md §12): each subcommand maps its flags onto one library
call.  Exit codes: 0 done; 2 bad input (the message names the file, the
field, the value and what is accepted; nothing is written); 3 the simulation
diverged (the message names the time and the signal; the trajectory up to
that point is kept).
"""

from __future__ import annotations

import argparse
import signal
import sys
import warnings
from collections.abc import Sequence

from mj_teleop import interrupts
from mj_teleop.cli._common import DEFAULT_SCENE
from mj_teleop.errors import (
    DivergenceError,
    Interrupted,
    MjTeleopError,
    SceneError,
    os_error_text,
)

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3
__all__ = ["DEFAULT_SCENE", "EXIT_BAD_INPUT", "EXIT_DIVERGED", "EXIT_OK", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``mj-teleop`` parser, one subcommand a module, each with its ``func`` set."""
    from mj_teleop.cli import analyze, compare, identify, paper, plot, render, run, serve, sweep

    parser = argparse.ArgumentParser(
        prog="mj-teleop",
        description="A MuJoCo testbed for delayed bilateral teleoperation without force sensors.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run.add_run_parser(sub)
    analyze.add_analyze_parser(sub)
    identify.add_identify_parser(sub)
    render.add_render_parser(sub)
    plot.add_plot_parser(sub)
    sweep.add_sweep_parser(sub)
    paper.add_paper_parser(sub)
    compare.add_compare_parser(sub)
    serve.add_serve_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; returns the exit code (0, 2 bad input, 3 diverged, 130/143 interrupted).

    ``argv`` None: the program itself (the console script, ``python -m``), which a
    signal after the command's end exits at once, quietly, 130/143 (``interrupts``);
    a caller's call (``argv`` given) gets its own handlers back."""
    with interrupts.handling(marked=True, program=argv is None), warnings.catch_warnings():
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
            return int(exc.code or 0)
        warnings.simplefilter("default")
        warnings.showwarning = _show_warning
        try:
            with interrupts.working():  # a signal raises only in here
                try:
                    code = int(args.func(args) or 0)
                except Exception:
                    # A signal raised inside a library's C code can come out as that
                    # library's error (matplotlib's Agg renderer makes it "ValueError:
                    # Invalid bounding box"): the remembered signal is what happened.
                    interrupts.raise_if_pending()
                    raise
                interrupts.raise_if_pending()  # a signal that a callback swallowed
            return code
        except SceneError as exc:
            print(f"mj-teleop: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except DivergenceError as exc:
            print(f"mj-teleop: error: {exc}", file=sys.stderr)
            return EXIT_DIVERGED
        except MjTeleopError as exc:
            print(f"mj-teleop: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print(f"\nmj-teleop: interrupted (SIGINT); {interrupts.left()}", file=sys.stderr)
            return 128 + signal.SIGINT
        except Interrupted as exc:
            print(f"\nmj-teleop: interrupted (signal {exc.signum}); {interrupts.left()}",
                  file=sys.stderr)
            return 128 + exc.signum
        except BrokenPipeError:  # stdout closed early (| head): the files are written
            sys.stderr.close()
            return EXIT_OK
        except OSError as exc:  # what no writer turned into an OutputError: still no traceback
            print(f"mj-teleop: error: {os_error_text(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning of mj-teleop's is one line on stderr: ``mj-teleop: warning: ...``.

    Another library's (a deprecation inside matplotlib's font parser, say) is not for
    the command's user: it is left out, so the command's output is the same on every
    supported build."""
    import os

    ours = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if not os.path.abspath(filename).startswith(ours + os.sep):
        return
    print(f"mj-teleop: warning: {message}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
