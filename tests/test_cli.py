"""The command line as a whole: help, version, the error boundary."""

from __future__ import annotations

from typer.testing import CliRunner

from choreo import __version__
from choreo.cli import app

runner = CliRunner()


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"choreo {__version__}"


def test_no_args_shows_help():
    result = runner.invoke(app, [])
    assert "Usage" in result.output


def test_unknown_command_fails():
    result = runner.invoke(app, ["no-such-command"])
    assert result.exit_code != 0


def _error_lines(result) -> list[str]:
    return [line for line in result.output.splitlines() if line.strip()]


def test_usage_errors_are_one_red_line_and_exit_1():
    # a missing argument, an out-of-range value, an unknown option: one line naming it, no usage box
    for args, words in (
        (["generate"], "Missing argument"),
        (["sample-style", "popping", "-n", "-1"], "-n"),
        (["generate", "song.wav", "--style", "x", "--seed", "-1"], "--seed"),
        (["--no-such-option"], "--no-such-option"),
        (["no-such-command"], "no-such-command"),
    ):
        result = runner.invoke(app, args)
        assert result.exit_code == 1, (args, result.output)
        lines = _error_lines(result)
        assert len(lines) == 1 and lines[0].startswith("error:") and words in lines[0], (args, result.output)
        assert "--help" in lines[0] and "Traceback" not in result.output


def test_a_batch_of_one_failure_is_one_line_naming_the_file_once(tmp_path):
    missing = tmp_path / "missing.npy"
    result = runner.invoke(app, ["evaluate", str(missing)])
    assert result.exit_code == 1
    lines = _error_lines(result)
    assert len(lines) == 1 and lines[0].count("missing.npy") == 1, result.output


def test_error_messages_are_printed_literally_not_as_markup(tmp_path):
    name = tmp_path / "song[red]x.wav"  # rich would eat "[red]" as a style tag
    result = runner.invoke(app, ["extract", str(name), "-o", str(tmp_path / "out")])
    assert result.exit_code == 1
    assert "song[red]x.wav" in result.output


COMMANDS = ("extract", "render", "train", "styles", "fit-style", "sample-style", "inspect-styles", "generate", "evaluate")


def test_every_command_help_teaches_with_an_example():
    for name in COMMANDS:
        result = runner.invoke(app, [name, "--help"], terminal_width=100)
        assert result.exit_code == 0, name
        assert "Examples" in result.output and f"choreo {name} " in result.output.split("Examples", 1)[1], name


def test_help_prose_is_reflowed_but_examples_keep_their_lines():
    from choreo.cli._common import reflow_help

    doc = """Summary line.

    A paragraph wrapped
    in the source.

    Examples:

      choreo a
      choreo b
    """
    assert reflow_help(doc) == "Summary line.\n\nA paragraph wrapped in the source.\n\nExamples:\n\n  choreo a\n  choreo b"


def test_help_lists_commands_by_use_and_generate_help_names_the_soundtrack():
    import re

    result = runner.invoke(app, ["--help"], env={"COLUMNS": "150"})
    assert result.exit_code == 0
    listed = re.findall(r"^│ ([a-z][a-z-]+) ", result.output, flags=re.M)
    assert listed[:3] == ["generate", "render", "styles"], listed
    assert listed[-1] == "train", listed
    result = runner.invoke(app, ["generate", "--help"], env={"COLUMNS": "150"})
    assert "soundtrack is the song" in " ".join(result.output.split())
