"""The README is a manual of at most 600 lines with the two commands on its first screen; its
longer pages live in docs/; every relative link of either resolves; neither carries the
project's work history (issue numbers)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _anchors(path: Path) -> set[str]:
    """GitHub's heading anchors of a markdown file."""
    out = set()
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"[^\w\- ]", "", title).replace(" ", "-"))
    return out


def test_readme_is_a_manual_with_the_two_commands_first():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 600, f"README.md has {len(lines)} lines; the measurements belong in docs/"
    first_screen = "\n".join(lines[:40])
    assert "pip install -e . && dynslam demo" in first_screen
    assert "pip install -e '.[test]' && pytest -q" in first_screen
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pytest -q" in ci and ".[test]" in ci  # CI runs the README's test command


def test_every_relative_link_resolves():
    assert len(PAGES) >= 10
    broken = []
    for page in PAGES:
        for target in LINK.findall(page.read_text()):
            if re.match(r"[a-z]+://", target):
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.name}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                broken.append(f"{page.name}: {target} (no such heading)")
    assert not broken, broken


def test_docs_are_listed_and_free_of_work_history():
    index = (ROOT / "docs" / "index.md").read_text()
    for page in PAGES[1:]:
        if page.name != "index.md":
            assert f"({page.name})" in index, f"docs/index.md does not list {page.name}"
    for page in PAGES:
        hits = re.findall(r"\bissue \d+|\btoday\b|this session|this stop", page.read_text(), flags=re.I)
        assert not hits, f"{page.name}: {hits}"


def test_results_pages_carry_their_commit_and_machine():
    """Every experiment that writes a results page signs it with experiments/provenance.py."""
    import subprocess
    import sys

    sys.path.insert(0, str(ROOT / "experiments"))
    try:
        from provenance import provenance
    finally:
        sys.path.pop(0)
    line = provenance()
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    if head:  # a git checkout (CI's clean clone is one)
        assert f"commit {head}" in line
    assert "cores" in line and "JAX" in line
    writers = [p for p in (ROOT / "experiments").glob("*.py") if "results" in p.read_text() and ".md" in p.read_text()
               and "write_text" in p.read_text()]
    assert writers
    unsigned = [p.name for p in writers if "provenance()" not in p.read_text()]
    assert not unsigned, f"results written without provenance(): {unsigned}"
