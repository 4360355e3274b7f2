"""Every relative link in the documentation leads somewhere.

For README.md and each docs/*.md, every Markdown link or image ``[text](target)`` outside fenced
code blocks (web and mail links aside) must name a file that exists, relative to the linking
file; a ``#fragment`` must be the GitHub anchor of a heading in the target Markdown file (a bare
``#fragment`` points into the linking file itself). The package's docstrings and comments name
sections as ``docs/NAME.md#anchor``, relative to the repository root; those are checked the same
way. A failure lists every broken link as ``file:line -> target``.
"""

from __future__ import annotations

import re
import unicodedata
from collections import Counter
from collections.abc import Iterable, Iterator
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parent.parent

# [text](target) or ![alt](target); the text may run over several lines.
MARKDOWN_LINK = re.compile(r"!?\[[^\]]*\]\(\s*([^)\s]+)[^)]*\)")
PYTHON_LINK = re.compile(r"\b(docs/[\w./-]+\.md#[\w-]+)")
HEADING = re.compile(r"^ {0,3}#{1,6}\s+(.+?)(?:\s+#+)?\s*$")
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")  # http:, https:, mailto:, ...


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lowercased, each space a '-', and every character other
    than a letter, a digit, '-' or '_' dropped (a link in the heading counts by its text).

    >>> slug("2026-12-16: the training core (x)")
    '2026-12-16-the-training-core-x'
    """
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    kept = "".join(c for c in text if c in "-_ " or unicodedata.category(c)[0] in "LNM")
    return kept.replace(" ", "-")


def prose_lines(text: str) -> list[str]:
    """The lines of a Markdown text with those of fenced code blocks blanked (numbers kept)."""
    lines, fence = [], ""
    for line in text.split("\n"):
        stripped = line.lstrip()
        if fence:
            fence = "" if stripped.startswith(fence) else fence
            lines.append("")
        elif stripped.startswith(("```", "~~~")):
            fence = stripped[:3]
            lines.append("")
        else:
            lines.append(line)
    return lines


def anchors(path: Path) -> set[str]:
    """The anchors of a Markdown file's headings; a repeated slug gets -1, -2, ... as on GitHub."""
    seen: Counter[str] = Counter()
    found = set()
    for line in prose_lines(path.read_text(encoding="utf-8")):
        if match := HEADING.match(line):
            anchor = slug(match.group(1))
            found.add(f"{anchor}-{seen[anchor]}" if seen[anchor] else anchor)
            seen[anchor] += 1
    return found


def markdown_links(path: Path) -> Iterator[tuple[int, str]]:
    """(line, target) of each relative link of a Markdown file, outside fenced code."""
    text = "\n".join(prose_lines(path.read_text(encoding="utf-8")))
    for match in MARKDOWN_LINK.finditer(text):
        target = match.group(1).strip("<>")
        if not SCHEME.match(target):
            yield text.count("\n", 0, match.start(1)) + 1, target


def python_links(path: Path) -> Iterator[tuple[int, str]]:
    """(line, target) of each docs/NAME.md#anchor a Python file names."""
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        for match in PYTHON_LINK.finditer(line):
            yield number, match.group(1)


def leads_somewhere(target: str, base: Path, source: Path) -> bool:
    """Whether a link target, relative to the folder ``base``, names an existing file and, for a
    #fragment into a Markdown file, one of its headings."""
    name, _, fragment = target.partition("#")
    path = (base / unquote(name)).resolve() if name else source
    if not path.exists():
        return False
    return not fragment or path.suffix != ".md" or unquote(fragment) in anchors(path)


def broken_links(markdown: Iterable[Path], python: Iterable[Path], root: Path) -> list[str]:
    """'file:line -> target' for every link that leads nowhere: Markdown links relative to their
    file, Python files' docs links relative to ``root``."""
    broken = []
    for path in markdown:
        for line, target in markdown_links(path):
            if not leads_somewhere(target, path.parent, path):
                broken.append(f"{path.relative_to(root)}:{line} -> {target}")
    for path in python:
        for line, target in python_links(path):
            if not leads_somewhere(target, root, path):
                broken.append(f"{path.relative_to(root)}:{line} -> {target}")
    return broken


MARKDOWN = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PYTHON = sorted((ROOT / "selfprior_mj").rglob("*.py"))


@pytest.mark.parametrize(
    ("heading", "anchor"),
    [
        ("2026-12-16: the training core (x)", "2026-12-16-the-training-core-x"),
        (
            "The paper's sequence length, and a tactile likelihood between 1.0 and 0.5",
            "the-papers-sequence-length-and-a-tactile-likelihood-between-10-and-05",
        ),
        ("The 5-joint arm, and a fifth `cpu` seed", "the-5-joint-arm-and-a-fifth-cpu-seed"),
        ("snake_case  kept — §4.2's shape", "snake_case--kept--42s-shape"),
        ("See [the task](task.md)", "see-the-task"),
    ],
)
def test_slug_follows_github(heading: str, anchor: str) -> None:
    assert slug(heading) == anchor


def test_every_link_in_the_docs_leads_somewhere() -> None:
    assert sum(1 for path in MARKDOWN for _ in markdown_links(path)) > 50
    assert sum(1 for path in PYTHON for _ in python_links(path)) > 10
    broken = broken_links(MARKDOWN, PYTHON, ROOT)
    assert not broken, "links that lead nowhere:\n" + "\n".join(broken)


def test_the_check_reports_a_planted_broken_link(tmp_path: Path) -> None:
    """A missing anchor, a missing file, a missing image and a missing anchor named in Python
    are each reported; a link in fenced code and the ones that resolve are not."""
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "b.md").write_text("# B's heading\n\n## Twice\n\n## Twice\n", encoding="utf-8")
    (docs / "a.md").write_text(
        "# A title\n"
        "[up](#a-title), [across](b.md#bs-heading), [again](b.md#twice-1), [web](https://x.org)\n"
        "[gone](#no-such-heading) and [a file\n"
        "that is not there](nowhere.md) and ![a picture](missing.png)\n"
        "```\n"
        "[in a fence](#fenced)\n"
        "```\n",
        encoding="utf-8",
    )
    (tmp_path / "code.py").write_text(
        '"""See docs/b.md#twice and docs/b.md#thrice."""\n', encoding="utf-8"
    )
    broken = broken_links([docs / "a.md", docs / "b.md"], [tmp_path / "code.py"], tmp_path)
    assert broken == [
        "docs/a.md:3 -> #no-such-heading",
        "docs/a.md:4 -> nowhere.md",
        "docs/a.md:4 -> missing.png",
        "code.py:1 -> docs/b.md#thrice",
    ]
