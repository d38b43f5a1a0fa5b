"""docs/cli.md stays in step with the command line: every command has a section, and every option
and argument of a command is named in its section (docs/cli.md)."""

from __future__ import annotations

import re
from pathlib import Path

import typer.main

from berthcli.cli import app

CLI_MD = Path(__file__).resolve().parents[2] / "docs" / "cli.md"


def commands(group, prefix: str = "berth") -> dict:
    """Every leaf command of the app by its full name ("berth orbit propagate"); typer builds
    click objects (its own copy of click: groups are the commands with ``commands``)."""
    out = {}
    for name, cmd in sorted(group.commands.items()):
        path = f"{prefix} {name}"
        if hasattr(cmd, "commands"):
            out |= commands(cmd, path)
        else:
            out[path] = cmd
    return out


def sections(text: str) -> dict[str, str]:
    """Level-2 sections of the doc: heading text -> body up to the next level-2 heading."""
    parts = re.split(r"^## (.+)$", text, flags=re.MULTILINE)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts), 2)}


def names(cmd) -> list[str]:
    """What the doc must name for a command: each option's flags (both of an on/off pair) and
    each argument in capitals."""
    out = []
    for param in cmd.params:
        if param.param_type_name == "option":
            out += [flag for flag in (*param.opts, *param.secondary_opts) if flag != "--help"]
        else:
            out.append(param.name.upper())
    return out


def named(body: str, name: str) -> bool:
    """An option named in backticks (`--out`, not a prefix of `--output`), or an argument in
    capitals as a word."""
    if name.startswith("-"):
        return re.search(r"`" + re.escape(name) + r"(?![\w-])", body) is not None
    return re.search(r"(?<![\w-])" + re.escape(name) + r"(?![\w-])", body) is not None


def missing(text: str) -> list[str]:
    """What docs/cli.md lacks, one message per command or option."""
    found = sections(text)
    out = []
    for path, cmd in commands(typer.main.get_command(app)).items():
        if path not in found:
            out.append(f"docs/cli.md has no section '## {path}' for the command {path!r}")
            continue
        out += [f"docs/cli.md, section '## {path}': {name} of {path!r} is not documented"
                for name in names(cmd) if not named(found[path], name)]
    return out


def test_every_command_and_option_is_in_docs_cli():
    problems = missing(CLI_MD.read_text(encoding="utf-8"))
    assert not problems, "\n".join(problems)


def test_the_check_names_what_a_doc_lacks():
    """The check fails on a doc with an option line or a section taken out, naming both."""
    text = CLI_MD.read_text(encoding="utf-8")
    line = next(x for x in text.splitlines() if x.startswith("| `--stall` |"))
    cut = text.replace(line + "\n", "")  # the usage line names it too, but not in backticks
    before = set(missing(text))  # what the doc lacks already is reported by the test above
    assert set(missing(cut)) - before == {
        "docs/cli.md, section '## berth calibrate': --stall of 'berth calibrate' is not "
        "documented"}
    start = text.index("## berth mission")
    no_mission = text[:start] + text[text.index("## berth orbit propagate"):]
    assert set(missing(no_mission)) - before == {
        "docs/cli.md has no section '## berth mission' for the command 'berth mission'"}


def test_every_group_has_its_commands_documented():
    """A command group (campaign, export, orbit, reference) is documented through its
    subcommands' sections."""
    group = typer.main.get_command(app)
    groups = [name for name, cmd in group.commands.items() if hasattr(cmd, "commands")]
    assert sorted(groups) == ["campaign", "export", "orbit", "reference"]
    found = sections(CLI_MD.read_text(encoding="utf-8"))
    for name in groups:
        assert any(h.startswith(f"berth {name} ") for h in found), name
