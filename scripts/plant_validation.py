"""The plant model against a measured pressurizer insurge (``npprl.plant.validation``), as
the table of docs/plant-model.md.

    python -m scripts.plant_validation [--out docs]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from npprl.plant.validation import LEVEL_END_PCT, Comparison, partially_full_insurge
from scripts.markdown import fill


def table(c: Comparison) -> str:
    lines = ["| time [s] | measured [kPa] | model [kPa] |", "|---|---|---|"]
    for t, m, p in zip(c.time_s, c.measured_pa, c.model_pa, strict=True):
        lines.append(f"| {t:.0f} | {m / 1e3:.0f} | {p / 1e3:.0f} |")
    lines.append(
        f"\nFinal level: model {c.model_level_end_pct:.1f} %, measured {LEVEL_END_PCT:.1f} %. "
        f"Pressure rise at the measured peak: model / measured = {c.peak_rise_ratio:.1f}."
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=None, help="docs folder whose plant-model.md to fill"
    )
    args = parser.parse_args(argv)
    text = table(partially_full_insurge())
    print(text)
    if args.out is not None:
        doc = args.out / "plant-model.md"
        doc.write_text(fill(doc.read_text(), "validation", text))
        print(f"wrote {doc}")


if __name__ == "__main__":
    main()
