"""The docs point only at files that ship with the repository."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def test_every_relative_link_resolves_inside_the_repository() -> None:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    checked = 0
    for page in pages:
        for target in LINK.findall(page.read_text()):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue  # a web address or an anchor on the same page
            path = (page.parent / target.partition("#")[0]).resolve()
            assert path.is_relative_to(ROOT), f"{page.name}: {target} is outside the repository"
            assert path.exists(), f"{page.name}: {target} does not exist"
            checked += 1
    assert checked >= 10  # the pattern still finds the docs' links


@pytest.mark.parametrize(
    ("record_file", "variant", "section"),
    [
        ("her-future-0.4.json", "her-future", "runs-0.4"),
        ("wide-paper.json", "task-wide_her-paper", "runs-0.5"),
        ("caps3.json", "base", "runs-caps3"),
    ],
)
def test_a_score_record_holds_its_ten_seed_table(
    record_file: str, variant: str, section: str
) -> None:
    """A score record in docs/records (what sweep-report pools in place of run folders that
    may be gone) has the scores docs/results.md's table of those runs shows, cell for cell:
    the sweep's own evaluation and ``make evaluate`` on the same seeds agree."""
    import json

    record = json.loads((ROOT / "docs" / "records" / record_file).read_text())
    scores = record["scores"][variant]
    text = (ROOT / "docs" / "results.md").read_text()
    block = text[text.index(f"<!-- begin:{section} -->") : text.index(f"<!-- end:{section} -->")]
    rows = [
        [c.strip() for c in r.strip("|").split("|")] for r in block.splitlines() if r[:2] == "| "
    ]
    seeds = [re.search(r"seed (\d+)", h).group(1) for h in rows[0][3:]]  # type: ignore[union-attr]
    compared = 0
    for cells in rows:
        if cells[0] in record["suites"] and len(cells) == len(rows[0]):  # not the IQM table
            for seed, cell in zip(seeds, cells[3:], strict=True):
                assert scores[seed][cells[0]] == int(cell.split("%")[0]) / 100, (seed, cells[0])
                compared += 1
        elif (m := re.fullmatch(r"\**seed (\d+)( \(shipped\))?\**", cells[0])) and len(cells) == 4:
            assert scores[m.group(1)]["test"] == int(cells[3].split("%")[0]) / 100, m.group(1)
            compared += 1
    assert compared == 10 * 8 and len(scores) == 10
