"""Two setups of one `ccgp evaluate` run, pair by pair: solved, median and mean execution
success of each, and the mean per-pair difference of success with its standard error.

    python benchmarks/paired_success.py runs/density_matched --pairs own-10:scenes-10 ... \
        [--planner CCGP-MP]

Each `A:B` names two setups that planned the same start/goal pairs (same world and seeds);
per delta, the difference B - A is over the pairs both solved.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import markdown_table

from ccgp_torch.report import read_rows


def cells(rows: list[dict], setup: str, planner: str) -> dict[tuple[float, int], dict]:
    """(delta, pair) -> the planner's row of the setup."""
    return {
        (r["delta"], r["pair"]): r for r in rows if r["setup"] == setup and r["planner"] == planner
    }


def compare(rows: list[dict], first: str, second: str, planner: str) -> list[dict]:
    a, b = cells(rows, first, planner), cells(rows, second, planner)
    out = []
    for delta in sorted({key[0] for key in a} & {key[0] for key in b}, reverse=True):
        pairs = sorted(p for d, p in a if d == delta and (d, p) in b)
        row: dict = {"setups": f"{first} / {second}", "delta": delta, "pairs": len(pairs)}
        for name, rows in ((first, a), (second, b)):
            solved = [rows[delta, p] for p in pairs if rows[delta, p]["solved"]]
            success = [100 * r["success_rate"] for r in solved]
            row[f"solved {name}"] = f"{len(solved)}"
            row[f"median {name}"] = float(np.median(success)) if success else None
            row[f"mean {name}"] = round(float(np.mean(success)), 2) if success else None
        both = [p for p in pairs if a[delta, p]["solved"] and b[delta, p]["solved"]]
        diff = np.array(
            [100 * (b[delta, p]["success_rate"] - a[delta, p]["success_rate"]) for p in both]
        )
        row["B - A"] = round(float(diff.mean()), 2) if len(diff) else None
        row["se"] = (
            round(float(diff.std(ddof=1) / np.sqrt(len(diff))), 2) if len(diff) > 1 else None
        )
        out.append(row)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--pairs", nargs="+", required=True, help="setups A:B")
    parser.add_argument("--planner", default="CCGP-MP")
    args = parser.parse_args()
    results = read_rows(args.run / "results.json")  # ccgp evaluate's rows
    for spec in args.pairs:
        first, second = spec.split(":")
        rows = compare(results, first, second, args.planner)
        print(markdown_table(rows, list(rows[0])) + "\n")


if __name__ == "__main__":
    main()
