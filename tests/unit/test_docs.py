"""The documentation a newcomer follows: every relative link in README.md and docs/*.md resolves
(to a file, and to a heading where it names one), every command in the README's command table
exists with the options it shows, and the pages speak of the system as it is, not of the
sessions that built it (dated figures live in docs/results/)."""

from __future__ import annotations

import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from cli.main import parser

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]  # the current truth
DATED = sorted((ROOT / "docs" / "results").glob("*.md"))  # measurements, by date and commit
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")
HISTORY = re.compile(r"\b(at|this|last) (stop|session)\b|\bstop [0-9]+\b")


def links(text: str) -> list[str]:
    """The targets of the Markdown links outside code."""
    return LINK.findall(INLINE_CODE.sub("", FENCE.sub("", text)))


def anchors(text: str) -> set[str]:
    """GitHub's anchors for a page's headings: lower case, punctuation dropped, spaces to '-',
    a repeated heading numbered from -1."""
    seen: dict[str, int] = {}
    found = set()
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", FENCE.sub("", text), re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        found.add(slug if count == 0 else f"{slug}-{count}")
    return found


def broken_links(page: Path) -> list[str]:
    broken = []
    for target in links(page.read_text()):
        if re.match(r"[a-z]+:", target):  # http(s), mailto: not ours to check offline
            continue
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        if not resolved.exists():
            broken.append(f"{target} (no such file)")
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved.read_text()):
            broken.append(f"{target} (no such heading)")
    return broken


def command_table(readme: str) -> list[list[str]]:
    """The `orchard ...` lines of the README's command table, comments dropped, as words."""
    section = readme.split("## The `orchard` command", 1)[1].split("\n## ", 1)[0]
    block = FENCE.search(section)
    assert block, "the command table's code block"
    lines = [line.split("  #", 1)[0].strip() for line in block.group(0).splitlines()]
    return [shlex.split(line) for line in lines if line.startswith("orchard ")]


def subcommand(words: list[str]) -> tuple[list[str], object]:
    """The leading words that name a (sub)command, and that command's parser."""
    path: list[str] = []
    current = parser()
    for word in words[1:]:
        choices = next((a.choices for a in current._actions
                        if a.__class__.__name__ == "_SubParsersAction"), None)
        if not choices or word not in choices:
            break
        path.append(word)
        current = choices[word]
    return path, current


def options_shown(words: list[str]) -> set[str]:
    """Every --option a command line shows, inside [optional] groups and a|b alternatives too."""
    return {part.strip("[]") for word in words for part in word.split("|")
            if part.strip("[]").startswith("--")}


def help_exit_status(path: list[str]) -> int:
    with contextlib.redirect_stdout(io.StringIO()), pytest.raises(SystemExit) as exit_:
        parser().parse_args([*path, "--help"])
    return exit_.value.code or 0


@pytest.mark.parametrize("page", PAGES + DATED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page: Path) -> None:
    assert broken_links(page) == []


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_pages_speak_of_the_system_not_of_sessions(page: Path) -> None:
    assert [line for line in page.read_text().splitlines() if HISTORY.search(line)] == []


def test_the_readme_stays_short() -> None:
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_every_command_in_the_readme_exists_with_its_options() -> None:
    commands = command_table((ROOT / "README.md").read_text())
    assert len(commands) >= 20
    for words in commands:
        path, command = subcommand(words)
        assert path, f"`{' '.join(words)}`: no such command"
        assert help_exit_status(path) == 0, " ".join(path)
        unknown = options_shown(words) - set(command._option_string_actions)
        assert not unknown, f"`orchard {' '.join(path)}` has no {sorted(unknown)}"


def test_the_checks_catch_what_they_are_for(tmp_path: Path) -> None:
    """A planted broken link, missing heading and unknown command or option are all found."""
    (tmp_path / "other.md").write_text("# A heading, with punctuation\n")
    page = tmp_path / "page.md"
    page.write_text("[ok](other.md#a-heading-with-punctuation) [gone](missing.md) "
                    "[no heading](other.md#nothing) `[in code](x.md)` [web](https://zenoh.io)\n")
    assert broken_links(page) == ["missing.md (no such file)", "other.md#nothing (no such heading)"]
    assert subcommand(["orchard", "harvest", "--now"])[0] == []
    path, command = subcommand(["orchard", "map", "build", "--roll", "free"])
    assert path == ["map", "build"]
    assert options_shown(["orchard", "map", "build", "[--rol|--json]"]) - set(
        command._option_string_actions) == {"--rol"}
