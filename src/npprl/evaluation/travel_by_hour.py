"""Device travel by hour of the episode, from operating records.

    npprl evaluate --controller C --suite S --episodes N --records DIR
    python -m npprl.evaluation.travel_by_hour DIR [DIR ...]

For each folder of per-second records (``npprl evaluate --records``), the mean travel per
episode of each device (the sum of its setpoint changes, in full strokes) in each hour of
plant time, so that one can see when a controller moves: in the first hour's transient,
or all along.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from npprl.plant import DEVICES


def travel_by_hour(records: Path) -> tuple[NDArray[np.float64], int]:
    """(hours, 5) mean travel per episode per hour of the CSV records in ``records``, and
    the number of episodes."""
    files = sorted(records.glob("*.csv"))
    if not files:
        raise FileNotFoundError(f"{records}: no operating records (*.csv)")
    total = np.zeros((0, len(DEVICES)))
    for f in files:
        with f.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        try:
            x = np.array([[float(r[d]) for d in DEVICES] for r in rows])
            t = np.array([float(r["time_s"]) for r in rows])
        except (KeyError, ValueError) as exc:
            raise ValueError(f"{f}: not an npprl operating record ({exc})") from None
        step = np.diff(t) > 0.0  # a record may repeat its last row
        if not step.any():
            continue
        hour = (t[:-1][step] // 3600).astype(int)  # each move in the hour it starts
        moves = np.abs(np.diff(x, axis=0))[step]
        hours = int(hour.max()) + 1
        if hours > total.shape[0]:
            total = np.vstack([total, np.zeros((hours - total.shape[0], len(DEVICES)))])
        np.add.at(total, hour, moves)
    return total / len(files), len(files)


def table(name: str, by_hour: NDArray[np.float64], episodes: int) -> str:
    head = "| hour | " + " | ".join(DEVICES) + " | total |"
    lines = [f"{name} ({episodes} episodes):", "", head, "|" + "---|" * (len(DEVICES) + 2)]
    for h, row in enumerate(by_hour):
        cells = " | ".join(f"{v:.2f}" for v in row)
        lines.append(f"| {h}–{h + 1} h | {cells} | {row.sum():.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("records", nargs="+", type=Path)
    args = parser.parse_args(argv)
    for folder in args.records:
        try:
            by_hour, n = travel_by_hour(folder)
        except (FileNotFoundError, ValueError) as exc:
            print(f"travel_by_hour: {exc}", file=sys.stderr)
            return 2
        print(table(str(folder), by_hour, n))
    return 0


if __name__ == "__main__":
    sys.exit(main())
