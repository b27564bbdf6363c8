"""The ffmpeg binary (imageio-ffmpeg's) and the pieces of every ffmpeg command choreo runs."""

from __future__ import annotations

from ..errors import OutputError


def ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # noqa: BLE001 - a missing binary is one clear message
        raise OutputError(f"no ffmpeg binary available (install imageio-ffmpeg): {exc}") from None


def ffmpeg_command() -> list[str]:
    """The start of every ffmpeg command here: no banner, no stdin, errors only, overwrite the temp output."""
    return [ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-y"]


def song_offset_args(offset: float) -> tuple[list[str], list[str]]:
    """ffmpeg arguments that put frame 0 at ``offset`` s of a song: (before its ``-i``: a seek, after: a
    delay filter for a negative offset)."""
    seek = ["-ss", f"{offset:.6f}"] if offset > 0 else []
    delay = ["-af", f"adelay=delays={int(round(-offset * 1000))}:all=1"] if offset < 0 else []
    return seek, delay


def last_error(errors, code: int) -> str:
    """ffmpeg's last stderr line (from the temp file ``errors``), else its exit code."""
    errors.seek(0)
    lines = [x.strip() for x in errors.read().decode(errors="replace").splitlines() if x.strip()]
    return lines[-1] if lines else f"exit code {code}"
