"""Style knowledge on the command line: ``styles``, ``fit-style``, ``sample-style``."""

from __future__ import annotations

import re
import secrets
from pathlib import Path
from typing import Annotated, List, Optional

import numpy as np
import typer

from ..api import accepted_fingerprints
from ..errors import ChoreoError, StyleError
from ._common import Force, ModelOpt, Quiet, Seed, failure_line, command, console, escape, out, print_paths, progress, short_path


_STYLE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


@command("styles")
def styles_command(
    model: ModelOpt = "default",
    migrate: Annotated[bool, typer.Option("--migrate", help="Move your style files from the shared folder (before one folder per model) into their models' folders; nothing is overwritten.")] = False,
) -> None:
    """List the styles you can name with --style: those shipped with the model and your own.

    Prints a table: name, whose it is (yours or the model's), how many coach windows and clips it was
    fitted on, description; then the folders. Only the styles this model can dance are listed (a note
    names those fitted for another model).
    Your own style files live in a folder per model, $CHOREO_STYLE_DIR/<model fingerprint>, else
    ~/.config/choreo/styles/<model fingerprint> (`choreo fit-style` writes there when no --out is given),
    so one name can be fitted for two models. Files from before, directly in the shared folder, are still
    read; --migrate moves each into its model's folder.

    Examples:

      choreo styles

      choreo styles --model runs/mine/model.pt

      choreo styles --migrate
    """
    from rich.table import Table

    from .. import api
    from ..styles import Style, legacy_user_styles, list_styles, user_model_dirs, user_style_dir

    if migrate:
        return _migrate()  # no model needed
    loaded = api.load_model(model)
    table = Table(title=f"styles for model {getattr(loaded, 'choreo_source', model)}")
    for column in ("name", "from", "windows", "clips", "description"):
        table.add_column(column, overflow="fold")
    dirs = api.style_dirs(loaded)
    shipped = Path(dirs[-1]) if getattr(loaded, "choreo_styles_dir", None) is not None else None
    root = user_style_dir()
    whose = {str(folder): "model's" if shipped is not None and Path(folder) == shipped else "yours" for folder in dirs}
    winner = dict(api.usable_styles(loaded))  # the file that a bare --style NAME reads (your own first)
    shadowed, others, old, listed = [], [], [], set()
    for folder in dirs:
        for name, path in list_styles([folder]):
            loses = winner.get(name) != path
            try:
                style = Style.load(path)
            except ChoreoError as exc:
                table.add_row(name, whose[str(folder)], "-", "-", f"[red]unreadable: {escape(str(exc))}[/]")
                continue
            if style.model_fingerprint not in accepted_fingerprints(loaded):
                others.append(name)  # --style NAME cannot be danced by this model: not offered (a note below)
                continue
            description = escape(style.description or "")
            if Path(folder) == root:
                old.append(name)
                description = "[dim](in the shared folder of before: `choreo styles --migrate`)[/] " + description
            if loses:
                shadowed.append(name)
                description = f"[dim](shadowed by yours: --style {name} reads yours)[/] " + description
                name = f"[dim]{name}[/]"
            elif whose[str(folder)] == "yours" and any(n == name for n, _ in _later(dirs, folder, list_styles)):
                description = "[bold](yours; wins over the shipped one)[/] " + description
            table.add_row(name, whose[str(folder)], str(style.n_windows), str(len(style.clips)), description)
            listed.add(path.stem)
    mine = {str(d) for d in dirs}
    others += [name for folder in user_model_dirs() if str(folder) not in mine for name, _ in list_styles([folder])]
    others = sorted({n for n in others if n not in listed})  # a name fitted for both: listed, not noted
    out.print(table)
    for folder in dirs:  # whole paths, never cut or folded inside a table cell
        if Path(folder) == root:
            if legacy_user_styles():
                out.print(f"shared:  {escape(short_path(folder))}  (from before one folder per model)", soft_wrap=True)
            continue
        what = "model's:" if whose[str(folder)] == "model's" else "yours:  "
        note = "" if Path(folder).is_dir() or what != "yours:  " else "  (none yet: `choreo fit-style` writes there)"
        if what == "yours:  " and folder != dirs[0]:
            continue  # a legacy fingerprint's folder: listed only by the styles it holds
        out.print(f"{what} {escape(short_path(folder))}{note}", soft_wrap=True)
    if others:
        console.print(f"[yellow]note:[/] not listed, fitted for another model: {', '.join(others)} "
                      f"(refit with `choreo fit-style CLIPS --name NAME --model {escape(str(model))}` to dance them with this one)",
                      soft_wrap=True)
    if old:
        console.print(f"[yellow]note:[/] {len(old)} of your styles {'is' if len(old) == 1 else 'are'} in the shared folder of before ({escape(short_path(root))}): "
                      "`choreo styles --migrate` moves each into its model's folder", soft_wrap=True)
    if shadowed:
        console.print(f"[yellow]note:[/] your own style(s) {', '.join(sorted(set(shadowed)))} shadow the shipped one(s) "
                      "of the same name; give the shipped file's path to use it", soft_wrap=True)


def _migrate() -> None:
    """`choreo styles --migrate`: each move on a line, each file left with its reason; exit 1 if any is left."""
    from ..styles import migrate_user_styles

    moved, left = migrate_user_styles()
    for old, new in moved:
        console.print(f"[green]moved[/] {escape(short_path(old))} -> {escape(short_path(new))}", soft_wrap=True)
    for path, why in left:
        why = why[len(str(path)) + 2:] if why.startswith(f"{path}: ") else why
        console.print(f"[yellow]left[/] {escape(short_path(path))}: {escape(why)}", soft_wrap=True)
    if not moved and not left:
        console.print("nothing to migrate: your styles are in their models' folders")
    if left:
        raise typer.Exit(1)


def _later(dirs, folder, list_styles):
    """The styles of the folders after ``folder`` (those that one of its styles would shadow)."""
    after = dirs[[str(d) for d in dirs].index(str(folder)) + 1 :]
    return list_styles(after) if after else []


@command("fit-style")
def fit_style_command(
    coach: Annotated[List[Path], typer.Argument(help="Coach clips or folders of clips: dance videos (mp4, mov, webm, mkv, avi), pack .npz, BVH, OpenPose folders, .npy.", show_default=False)],
    out_path: Annotated[Optional[Path], typer.Option("--out", "-o", help="Style file to write (default: <name>.json in your style folder for the model, see `choreo styles`).")] = None,
    name: Annotated[Optional[str], typer.Option("--name", "-n", help="The style's name (default: the --out file's stem, else the first input's name).")] = None,
    description: Annotated[str, typer.Option("--description", "-d", help="One line shown by `choreo styles`.")] = "",
    layout: Annotated[Optional[str], typer.Option("--layout", help="Joint order of plain .npy clips (choreo21, body25, coco17, coco18, mpi15), as in extract and render.")] = None,
    source_fps: Annotated[Optional[float], typer.Option("--source-fps", help="Frame rate of clips that do not store one (OpenPose, .npy; default 30), as in extract and render.")] = None,
    trim_start: Annotated[Optional[float], typer.Option("--trim-start", min=0.0, help="Seconds to cut from the start of every clip (default: a BVH's calibration T-pose is found and cut; 0 keeps it).")] = None,
    trim_end: Annotated[Optional[float], typer.Option("--trim-end", min=0.0, help="Seconds to cut from the end of every clip (default: as --trim-start).")] = None,
    person: Annotated[Optional[str], typer.Option("--person", help="The dancer of each video: N (1 = the leftmost). Default: the largest and most central.")] = None,
    model: ModelOpt = "default",
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Learn a style from coach dances: writes a style [bold].json[/], the Gaussian of how much it favours each prototype move.

    Every clip is cut into the style learner's windows; their attention weights are fitted with a
    Gaussian. Clips that cannot be read are skipped and listed (exit code 1, the style is still written).

    Examples:

      choreo fit-style coach/popping/ --out popping.json

      choreo fit-style my-clips/*.bvh --name robot      (then: choreo generate song.wav --style robot)

      choreo fit-style coach-class.mp4 --name coach     (poses from the video: extracted once, then cached)
    """
    from .. import api
    from ..io_utils import check_writable
    from ..styles import model_style_dir, user_style_dir

    if name is not None and not name.strip():
        raise StyleError("--name is empty: give the style a name (letters, digits, '-', '_' and '.'), or leave --name out")
    name = name or (out_path.stem if out_path else Path(coach[0]).resolve().name.split(".")[0])
    if not _STYLE_NAME.fullmatch(name):
        raise StyleError(
            f"--name {name!r}: a style name is letters, digits, '-', '_' and '.', not starting with '.' or '-' "
            "(it is the file name in your style folder and what --style and --mix take)"
        )
    if out_path is not None and out_path.suffix.lower() != ".json":
        raise StyleError(f"--out {out_path}: a style file must end in .json (that is how --style tells a file from a name)")
    if source_fps is not None and not (0 < source_fps < float("inf")):
        raise StyleError(f"--source-fps must be a number > 0, got {source_fps}")
    if layout is not None:
        from ..skeleton import LAYOUTS

        if layout not in LAYOUTS:
            raise StyleError(f"--layout {layout!r}: unknown layout (choose {', '.join(LAYOUTS)})")
    if out_path is not None:
        check_writable(out_path, force)  # before the model loads
    loaded = api.load_model(model)
    if out_path is None:  # your folder for this model: one name can be fitted for two models
        out_path = model_style_dir(loaded.fingerprint) / f"{name}.json"
        check_writable(out_path, force)
        before = user_style_dir() / out_path.name  # the same name in the shared folder of before, for this model
        if before.is_file() and _belongs(before, loaded):
            check_writable(before, force)  # it would be shadowed: the same as overwriting it (it stays, with --force)
    shipped = getattr(loaded, "choreo_styles_dir", None)
    if shipped is not None and out_path.parent.resolve() in _user_dirs(loaded) and (Path(shipped) / f"{out_path.stem}.json").is_file() and not quiet:
        console.print(f"[yellow]warning:[/] your style {out_path.stem!r} will shadow the shipped style of that name: "
                      f"--style {out_path.stem} will read {out_path} (give --name to choose another name; "
                      f"the shipped one stays at {Path(shipped) / (out_path.stem + '.json')})", soft_wrap=True)
    with progress(quiet, transient=True) as bar:
        task = bar.add_task("reading clips", total=None)
        style, failures = api.fit_style(coach, name, loaded, description, progress=lambda d, t: bar.update(task, completed=d, total=t),
                                        layout=layout, source_fps=source_fps, trim_start=trim_start, trim_end=trim_end,
                                        person=person)
    style.save(out_path, force=force)
    for path, reason in failures:
        console.print(f"[yellow]skipped[/] {escape(failure_line(path, reason))}", soft_wrap=True)
    if quiet:
        print_paths([out_path])
    else:
        seconds = style.fit_info.get("distinct_seconds")
        moves = f", {seconds:.0f} s of distinct moves" if seconds is not None else ""
        console.print(f"[green]wrote[/] {escape(str(out_path))}: style {style.name!r} from {len(style.clips)} clip(s), {style.n_windows} windows{moves}",
                      soft_wrap=True)  # one line, never broken inside the path
        for note in _video_notes(style, person):
            console.print(note, soft_wrap=True)
        if seconds is not None and seconds < api.SHORT_STYLE_SECONDS:
            console.print(f"[yellow]warning:[/] only {seconds:.0f} s of distinct moves: a 3-minute dance repeats each of them "
                          f"about {180 / max(seconds, 1):.0f} times (give {api.SHORT_STYLE_SECONDS:.0f} s or more of coach clips)", soft_wrap=True)
    if failures:
        raise typer.Exit(1)


def _belongs(path: Path, model) -> bool:
    """Whether a style file is one this model dances (an unreadable one: no)."""
    from ..styles import Style

    try:
        return Style.load(path).model_fingerprint in accepted_fingerprints(model)
    except ChoreoError:
        return False


def _user_dirs(model) -> set:
    from .. import api

    dirs = api.style_dirs(model)
    return {Path(d).resolve() for d in (dirs[:-1] if getattr(model, "choreo_styles_dir", None) is not None else dirs)}


def _video_notes(style, person) -> list[str]:
    """For each video the style was fitted from: which dancer, when others were seen (from the pose cache)."""
    from ..errors import ChoreoError
    from ..pose.video import is_video

    notes = []
    for clip in getattr(style, "clips", []) or []:
        path = Path(clip.get("path", "") if isinstance(clip, dict) else str(clip))
        if not (is_video(path) and path.is_file()):
            continue
        try:
            from ..pose import read_video

            poses = read_video(path, person=person)  # the cache the fit just wrote: no second extraction
        except ChoreoError:
            continue
        if len(poses.people) > 1:
            which = "the largest and most central" if poses.auto else "as --person asked"
            notes.append(f"{path.name}: {len(poses.people)} dancers seen (1 to {len(poses.people)} from the left); "
                         f"the style is dancer {poses.chosen[0]}'s, {which} (--person N picks another)")
    return notes


@command("sample-style")
def sample_style_command(
    style: Annotated[str, typer.Argument(help="A style name or style .json file.", show_default=False)],
    n: Annotated[int, typer.Option("-n", min=1, help="How many samples.")] = 5,
    seed: Seed = None,
    spread: Annotated[float, typer.Option("--spread", min=0.0, help="Scale of the style's spread (0 = its mean).")] = 1.0,
    out_path: Annotated[Optional[Path], typer.Option("--out", "-o", help="Write the samples (weights + embeddings) as JSON.")] = None,
    model: ModelOpt = "default",
    force: Force = False,
) -> None:
    """Draw attention weights from a style's Gaussian, and the style embeddings they give: a table, or JSON with -o.

    Each sample is 4 heads x 10 prototype weights (each head sums to 1). Without --out, prints a
    table: per sample, the favourite prototype of each head and its weight.

    Examples:

      choreo sample-style popping -n 3 --seed 0

      choreo sample-style my-style.json -n 100 --spread 0.5 -o samples.json

      choreo sample-style "popping=0.7,locking=0.3" -n 5
    """
    from rich.table import Table

    from .. import api
    from ..io_utils import check_writable, save_json

    if out_path is not None:
        check_writable(out_path, force)
    if seed is None:  # draw one, so the JSON records how to get these samples again
        seed = secrets.randbits(31)
    attention, embeddings = api.sample_style(style, n, model=model, seed=seed, spread=spread)
    if out_path is not None:
        save_json(
            out_path,
            {"style": style, "seed": seed, "spread": spread, "attention": np.round(attention, 6).tolist(), "embeddings": np.round(embeddings, 6).tolist()},
            force=force,
        )
        console.print(f"[green]wrote[/] {n} samples to {out_path}")
        return
    table = Table(title=f"{n} samples of {style} (spread {spread})")
    table.add_column("sample")
    for h in range(attention.shape[1]):
        table.add_column(f"head {h + 1}: top prototype (weight)")
    table.add_column("|embedding|")
    for i, sample in enumerate(attention):
        cells = [f"p{int(np.argmax(w)) + 1} ({w.max():.2f})" for w in sample]
        table.add_row(str(i + 1), *cells, f"{np.linalg.norm(embeddings[i]):.3f}")
    out.print(table)


@command("inspect-styles")
def inspect_styles_command(
    styles: Annotated[Optional[List[str]], typer.Argument(help="Style names or files (default: every style of the model).", show_default=False)] = None,
    out_dir: Annotated[Path, typer.Option("--out-dir", "-o", help="Folder for the PNG figures.")] = Path("."),
    n: Annotated[int, typer.Option("-n", min=2, help="Samples drawn from each style's Gaussian.")] = 300,
    seed: Annotated[int, typer.Option("--seed", "-s", min=0, help="Random seed of the samples (same seed, same figures).")] = 0,
    model: ModelOpt = "default",
    force: Force = False,
) -> None:
    """Draw the paper's Fig. 3 and Fig. 4 for your styles: writes [bold]style-pca.png[/] and [bold]style-attention.png[/].

    [bold]style-pca.png[/]: the style embeddings of samples of each style, on their first two principal
    components (do the styles form separate clusters?). [bold]style-attention.png[/]: how much each style
    favours each prototype move, per attention head (mean bar, 5-95 % whisker).

    Examples:

      choreo inspect-styles -o figures/                  (every style of the model)

      choreo inspect-styles popping locking my-style.json -n 500 -o figures/
    """
    from .. import api
    from ..figures import attention_figure, pca_figure, write_png
    from ..io_utils import check_writable

    loaded = api.load_model(model)
    if not styles:
        styles = sorted({name for name, _ in api.usable_styles(loaded)})
        if not styles:
            raise ChoreoError("no styles found for this model (fit one with `choreo fit-style`)")
    targets = [out_dir / "style-pca.png", out_dir / "style-attention.png"]
    for path in targets:
        check_writable(path, force)
    attention, embeddings = {}, {}
    for k, name in enumerate(styles):
        attention[name], embeddings[name] = api.sample_style(name, n, model=loaded, seed=None if seed is None else seed + k)
    write_png(targets[0], pca_figure(embeddings, f"style embeddings of {n} samples per style (PCA)"), force)
    write_png(targets[1], attention_figure(attention, "attention weights per (head, prototype), per style"), force)
    console.print(f"[green]wrote[/] {targets[0]} and {targets[1]}")
