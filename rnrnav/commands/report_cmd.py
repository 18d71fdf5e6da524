"""`rnrnav report RUN... --out DIR` and `rnrnav compare RUN_A RUN_B`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rnrnav.output import print_result


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="one HTML page, its Markdown twin and report.json from eval-render, localize "
                       "(or localize-table) and navigate runs: the Table I-III analogs, plots, provenance",
                       description="Read finished runs (directories holding metrics.json; a localize-table "
                       "directory stands for its runs) and write DIR/report.html (self-contained, plots embedded), "
                       "DIR/report.md with DIR/figures/, and DIR/report.json (written last).")
    p.add_argument("runs", nargs="+", type=Path, help="run directories, any mix of kinds")
    p.add_argument("--out", type=Path, required=True, help="report directory")
    p.add_argument("--force", action="store_true", help="overwrite an earlier report in --out")
    p.add_argument("--json", action="store_true", help="print where the report went as JSON")
    p.set_defaults(run=run)

    c = sub.add_parser("compare", help="two runs of one kind side by side, each figure's difference (B - A)")
    c.add_argument("a", type=Path, help="run A")
    c.add_argument("b", type=Path, help="run B")
    c.add_argument("--json", action="store_true")
    c.set_defaults(run=run_compare)


def run(args: argparse.Namespace) -> int:
    from analyses.report import ReportConfig, write_report

    result = write_report(ReportConfig(tuple(str(r) for r in args.runs), args.out, args.force))
    print_result(args.json, result.to_dict(), lambda: (
        f"report of {result.runs} run(s) ({', '.join(f'{v} {k}' for k, v in result.kinds.items())}):\n"
        f"  {result.html}  (open it in a browser)\n  {result.markdown}\n  {result.json}"))
    return 0


def run_compare(args: argparse.Namespace) -> int:
    from analyses.compare_runs import compare_runs

    result = compare_runs(args.a, args.b)
    print_result(args.json, result.to_dict(), result.to_text)
    return 0
