"""``msr-report PATH --out DIR``: figures and a markdown summary of a run's bag or of a campaign folder.

PATH is a run folder (``runs/X/`` holding ``bag/``, ``scenario.yaml`` and ``result.json``), a bag
folder, a bag's ``.mcap`` file, or a campaign folder written by ``msr-campaign`` (``results.csv``,
``spec.yaml``). The files written are printed one per line.

Exit codes: 0 done; 2 a PATH that is none of these, a damaged bag or table (the message names the
file), or an ``--out`` that cannot be written.
"""

from __future__ import annotations

import sys
from pathlib import Path

from msr_common import cli_args
from msr_orchestrator.bag.reader import BagError
from msr_orchestrator.report import ReportError
from msr_orchestrator.report.bag_report import render_bag_report
from msr_orchestrator.report.campaign_report import is_campaign, render_campaign_report


def _is_bag_folder(folder: Path) -> bool:
    return folder.is_dir() and ((folder / "metadata.yaml").is_file() or any(folder.glob("*.mcap")))


def locate_bag(path: Path) -> tuple[Path, Path]:
    """``(bag, run folder)`` for a run folder, a bag folder or an ``.mcap`` file; the run folder is the bag
    folder's parent (where ``msr-run`` writes ``scenario.yaml`` and ``result.json``)."""
    if path.is_file() and path.suffix == ".mcap":
        return path, path.parent.parent
    if _is_bag_folder(path / "bag"):
        return path / "bag", path
    if _is_bag_folder(path):
        return path, path.parent
    what = "does not exist" if not path.exists() else "is neither a bag (folder or .mcap) nor a run or campaign folder"
    raise ReportError(f"{path}: {what}")


def main(argv: list[str] | None = None) -> int:
    p = cli_args.Parser(prog="msr-report", description=__doc__.split("\n")[0])
    p.add_argument("path", type=Path, help="run folder, bag folder, .mcap file, or campaign folder")
    p.add_argument("--out", type=cli_args.output_dir, required=True, help="folder for the figures and report.md")
    args = p.parse_args(argv)
    try:
        if is_campaign(args.path):
            files = render_campaign_report(args.path, args.out)
        else:
            bag, run_dir = locate_bag(args.path)
            files = render_bag_report(bag, run_dir, args.out)
    except (ReportError, BagError) as err:
        print(f"msr-report: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"msr-report: {err.filename or args.out}: cannot write ({err.strerror})", file=sys.stderr)
        return 2
    for f in files:
        print(f)
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
