"""``choreo models``: the shipped models that --model names (read from the registry; nothing is loaded)."""

from __future__ import annotations

from ._common import command, escape, out, short_path


@command("models")
def models_command() -> None:
    """List the shipped models that [bold]--model NAME[/] takes; the default is marked.

    Prints a table: name, its file's size, how many styles ship with it, description. --model also
    takes a path to a .pt file or a training run folder (`choreo train`).

    Examples:

      choreo models

      choreo generate song.mp3 --style locking --model gendance-v2
    """
    from rich.table import Table

    from ..registry import default_model_name, models_dir, registry

    entries = registry()
    default = default_model_name()
    table = Table(title=f"models in {escape(short_path(models_dir()))}")
    for column in ("name", "size", "styles", "description"):
        table.add_column(column, overflow="fold")
    for name, entry in sorted(entries.items(), key=lambda item: (item[0] != default, item[0])):
        size = f"{entry.path.stat().st_size / 1e6:.1f} MB" if entry.path.is_file() else "[red]missing[/]"
        styles = len(list(entry.styles_dir.glob("*.json"))) if entry.styles_dir.is_dir() else 0
        label = f"[bold]{name}[/] (default)" if name == default else name
        table.add_row(label, size, str(styles), escape(entry.description))
    if not entries:
        out.print("no models are shipped in this install: give --model PATH to a .pt file")
        return
    out.print(table)

