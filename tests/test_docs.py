"""The docs agree with themselves: the overview links every page, the README quotes the benchmarks' current figures."""

from __future__ import annotations

import re

from tests.common import ROOT


def test_the_overview_links_every_page_of_the_site():
    """Regression: docs/index.md did not link the reachability, ranking and datasets pages."""
    pages = re.findall(r"^\s*- [^:]+: (\S+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), flags=re.MULTILINE)
    overview = (ROOT / "docs" / "index.md").read_text()
    assert {"reachability.md", "ranking.md", "datasets.md"} <= set(pages)
    missing = [page for page in pages if page != "index.md" and f"]({page}" not in overview]
    assert missing == []


def test_the_readme_quotes_the_quality_figures_the_benchmarks_give_as_current():
    """Regression: the README said 14.3 s and 3.2 s for the runs benchmarks.md measured at 13.5 s and 3.44 s."""
    readme = (ROOT / "README.md").read_text()
    benchmarks = (ROOT / "docs" / "benchmarks.md").read_text()
    current = benchmarks[benchmarks.index("## Datasets, fingertips and ranking on a quiet machine"):]
    quoted = re.findall(r"^graspscan quality box\.parquet .*: ([\d.]+) s$", readme, flags=re.MULTILINE)
    assert len(quoted) == 2
    for seconds in quoted:
        assert f"3,558 grasps in {seconds} s" in current, seconds
