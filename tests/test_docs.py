"""The README and docs/ point at files that exist, and the README's held-out table is the committed summary."""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    broken = []
    for target in LINK.findall(page.read_text()):
        if re.match(r"^[a-z]+://", target) or target.startswith(("#", "mailto:")):
            continue
        path = (page.parent / target.split("#")[0]).resolve()
        if not path.exists():
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)} links to missing {broken}"


def test_the_readme_headline_table_is_the_heldout_summary():
    """Each row of the README's held-out table, every figure in it, is what docs/results/heldout/summary.json holds."""
    summary = json.loads((ROOT / "docs" / "results" / "heldout" / "summary.json").read_text())
    final = summary["final_return"]
    (steer,) = summary["latent_rules"]
    columns = ["PPO (1.3M)", "PPO rl-zoo3 (1.3M)", "GenPO-zero (1M)", steer]

    def spread(entry: dict | None) -> str:
        if entry is None:
            return "–"
        return f"{entry['mean']:.1f} ± {entry['std']:.1f}" if entry["seeds"] > 1 else f"{entry['mean']:.1f}"

    readme = (ROOT / "README.md").read_text()
    rows = re.findall(r"^\| ([A-Za-z0-9]+-v\d) \([^)]*\) \| (.*) \|$", readme, flags=re.MULTILINE)
    assert [task for task, _ in rows] == [task for task in summary["spec"]["tasks"] if task in final["GenPO-zero (1M)"]]
    for task, cells in rows:
        *returns, paired = cells.split(" | ")
        assert returns == [spread(final[column].get(task)) for column in columns], task
        difference = summary["latent_rules"][steer][task]["steer_minus_zero"]
        low, high = difference["mean_ci95"]
        assert paired == (
            f"{difference['mean']:+.1f} [{low:+.1f}, {high:+.1f}], {difference['wins']} of {difference['seeds']} seeds"
        ), task
    landed = re.search(r"\((\d+) of (\d+) so far\)", readme)
    if landed is not None:
        assert [int(landed.group(1)), int(landed.group(2))] == [summary["cells_done"], summary["cells_total"]]


def test_the_readme_main_job_output_is_its_committed_pipeline_json():
    """The main job's printed rules, validation sentence and wall times in the README are what `sgpo pipeline` wrote."""
    from sgpo_sb3.steer.validation import verdict_line

    record = json.loads((ROOT / "docs" / "results" / "main_job" / "pipeline.json").read_text())
    readme = (ROOT / "README.md").read_text()
    block = readme[readme.index("## The main job") : readme.index("## Python quick start")]
    for rule, figures in record["rules"].items():
        line = f"{rule:<8} {figures['mean']:>12.2f} {figures['std']:>11.2f} {figures['smoothness']:>18.4f}"
        assert line in block, rule
    rows = re.findall(r"^(random|zero|steer|deployed) ", block, flags=re.MULTILINE)
    assert rows == list(record["rules"])
    assert verdict_line(record["validation"]) in block
    wall = record["wall_s"]
    assert (
        f"{wall['stage1'] / 60:.1f} min for stage 1, {wall['stage2'] / 60:.1f} for stage 2, "
        f"{wall['validation_and_evaluation'] / 60:.1f} for validation and evaluation"
    ) in block.replace("\n", " ")
