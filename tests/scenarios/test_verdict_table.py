"""The verdict grids as a whole: one per registered scenario, and the README's "Verdicts"
table equal to what the grid runs give.

The table is rebuilt from the memoised runs the scenario suites made in this session
(``support.run``: the same keys as their grid cases), so it costs no simulation of its own
when the suites ran; alone, it runs every grid once.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mjslip.lab import verdicts
from mjslip.protocols import scenario as scenario_mod

README = Path(__file__).resolve().parents[2] / "README.md"
HEADING = "## Verdicts"


def readme_table() -> list[str]:
    """The lines of the first Markdown table under the README's "Verdicts" heading."""
    lines = README.read_text().splitlines()
    assert HEADING in lines, f"README.md has no {HEADING!r} section"
    rest = lines[lines.index(HEADING) + 1:]
    start = next(i for i, line in enumerate(rest) if line.startswith("| scenario |"))
    table = []
    for line in rest[start:]:
        if not line.startswith("|"):
            break
        table.append(line)
    return table


def test_every_registered_scenario_has_a_verdict_grid():
    assert set(verdicts.GRIDS) == set(scenario_mod.registered())
    for name, points in verdicts.GRIDS.items():
        labels = [p.label for p in points]
        assert len(set(labels)) == len(labels), (name, labels)


@pytest.mark.slow  # every grid point, run
def test_readme_table_is_what_the_grids_give(tools):
    rows = []
    for name, points in verdicts.GRIDS.items():
        for p in points:
            r = tools.run(name, p.speed_kmh, p.mu, p.sets, p.seed)
            rows.append(verdicts.outcome(name, p, r.scenario, r.metrics))
    assert readme_table() == verdicts.markdown(rows).splitlines(), (
        "README.md's Verdicts table is stale: regenerate it with `mjslip verdicts --markdown`")
