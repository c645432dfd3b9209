"""The documentation's command blocks (docs/**/*.md), for the tests that run them.

A fenced block whose language is console, bash, sh or shell is a command block. Each is
either run by a test, named ``:name: cmd-...`` (a ``{code-block}``) with the name in a test
under test/ that runs :func:`docs_command` of it, or its first line is ``# not run:
REASON`` (docs/development/docs.md, "Command blocks").
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from markdown_it import MarkdownIt

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
COMMAND_LANGUAGES = frozenset({"console", "bash", "sh", "shell"})
DIRECTIVES = ("{code-block}", "{code}", "{sourcecode}")
NOT_RUN = re.compile(r"^#\s*not run:\s*(?P<reason>\S.*)$")
NAME = re.compile(r"^cmd-[a-z0-9][a-z0-9-]*$")


@dataclass(frozen=True)
class CommandBlock:
    """One command block of a page: where it is, its ``:name:`` (or None), its text."""

    page: str
    line: int  # 1-based line of the opening fence
    name: str | None
    text: str

    @property
    def not_run_reason(self) -> str | None:
        first = self.text.lstrip("\n").split("\n", 1)[0].strip()
        m = NOT_RUN.match(first)
        return m.group("reason").strip() if m else None


def command_blocks(markdown: str, page: str = "<page>") -> list[CommandBlock]:
    """The command blocks of one MyST page."""
    blocks = []
    for tok in MarkdownIt("commonmark").parse(markdown):
        if tok.type != "fence":
            continue
        info = tok.info.strip().split()
        options: dict[str, str] = {}
        body = tok.content
        if info and info[0] in DIRECTIVES:
            language = info[1] if len(info) > 1 else ""
            lines = body.split("\n")
            while lines and lines[0].startswith(":"):  # the directive's :key: value lines
                key, _, value = lines.pop(0)[1:].partition(":")
                options[key.strip()] = value.strip()
            body = "\n".join(lines)
        else:
            language = info[0] if info else ""
        if language in COMMAND_LANGUAGES:
            line = (tok.map[0] + 1) if tok.map else 0
            blocks.append(CommandBlock(page, line, options.get("name"), body.strip("\n")))
    return blocks


def pages() -> list[Path]:
    """Every MyST page of the site (not the build output)."""
    return sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.relative_to(DOCS).parts)


def all_command_blocks() -> list[CommandBlock]:
    return [b for p in pages()
            for b in command_blocks(p.read_text(encoding="utf-8"), str(p.relative_to(ROOT)))]


def problems(blocks: list[CommandBlock], test_sources: str) -> list[str]:
    """What is wrong with ``blocks``: a block neither named in ``test_sources`` (the text of
    the tests) nor marked not run; a name used twice or not of the form cmd-..."""
    out = []
    seen: dict[str, CommandBlock] = {}
    for b in blocks:
        where = f"{b.page}:{b.line}"
        if b.name is not None:
            if not NAME.match(b.name):
                out.append(f"{where}: :name: {b.name!r} is not cmd-<lowercase-words>")
            elif b.name in seen:
                out.append(f"{where}: :name: {b.name} is also used at "
                           f"{seen[b.name].page}:{seen[b.name].line}")
            elif f'"{b.name}"' not in test_sources and f"'{b.name}'" not in test_sources:
                out.append(f"{where}: command block {b.name} is run by no test under test/")
            seen[b.name] = b
        elif b.not_run_reason is None:
            out.append(f"{where}: command block neither run by a test (:name: cmd-...) nor "
                       "marked '# not run: REASON'")
    return out


def commands(block: CommandBlock) -> str:
    """The shell commands of a block: its ``$ ``-prompted lines without the prompt (their
    ``\\``-continued lines too), or the whole block when it has no prompt."""
    lines = block.text.split("\n")
    if not any(line.startswith("$ ") for line in lines):
        return block.text + "\n"
    out, going_on = [], False
    for line in lines:
        if line.startswith("$ "):
            out.append(line[2:])
        elif going_on:
            out.append(line)
        else:
            continue
        going_on = line.rstrip().endswith("\\")
    return "\n".join(out) + "\n"


def docs_command(name: str) -> str:
    """The commands of the command block named ``name`` in the docs, to run in a test."""
    found = [b for b in all_command_blocks() if b.name == name]
    if len(found) != 1:
        raise LookupError(f"{len(found)} command blocks named {name!r} in docs/")
    return commands(found[0])
