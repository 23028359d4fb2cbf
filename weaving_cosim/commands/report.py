"""``weaving-cosim report DIR``: HTML safety report (and CSV tables) of a batch folder."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="write the HTML safety report of a batch output folder",
                       description="Compute safety statistics from every case log of a batch folder and write "
                                   "a self-contained report.html with figures, plus CSV tables.")
    p.add_argument("out", help="batch output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from analysis.report import write_report

    print(f"report: {write_report(args.out)}")
    return 0
