"""``mj-teleop paper``: the paper's experiments (Figs. 5-11) and claims as one report."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["add_paper_parser", "paper_main"]

DEFAULT_OUT = Path("runs") / "paper"


def add_paper_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``paper`` to the CLI's subparsers; it runs ``paper_main``."""
    p = subparsers.add_parser(
        "paper", help="redo the paper's experiments: REPORT.md with Figs. 5-11 and its claims",
        description="Run the experiments of the paper's section 5 on the Table 2 gains and on "
                    "the scaled gains, and write DIR/REPORT.md with the figures, the claims "
                    "table and the run folders behind them.")
    p.add_argument("--out", default=str(DEFAULT_OUT), metavar="DIR",
                   help=f"output folder, replaced as a whole (default {DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true",
                   help="shorter runs and fewer points (for CI; under a minute)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=paper_main)
    return p


def paper_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop paper``: redo the experiments into ``--out`` (replaced as a whole:
    REPORT.md, ``figures/``, ``runs/``) and print each claim's verdicts; returns 0."""
    from mj_teleop.paper import write_paper
    from mj_teleop.progress import ProgressBar

    bar = None if args.quiet else ProgressBar.maybe("paper", counts=True)
    try:
        report = write_paper(args.out, quick=args.quick, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    for c in report.claims:
        print(f"  {' / '.join(c.verdicts):<30}  {c.text}")
    print(f"wrote {report.out}/REPORT.md, {len(report.figures)} figures, runs/")
    return 0
