"""Video files through imageio: MP4 (H.264 by the ffmpeg binary of the ``imageio-ffmpeg`` wheel) and GIF (Pillow).

Both are written to a temporary file in the target's folder and renamed at the end, so a killed render
leaves either the previous file or none, never half a video.
"""

from __future__ import annotations

import os
import pathlib
import warnings

from crane_mjx.errors import UserError

FORMATS = (".mp4", ".gif")
MISSING = "rendering videos needs imageio and imageio-ffmpeg: pip install -e '.[render]' -c constraints-cpu.txt"


def check_path(path: pathlib.Path) -> None:
    if path.suffix.lower() not in FORMATS:
        raise UserError(f"--out: the video's name must end in {' or '.join(FORMATS)}, got {path.name!r}")
    if not path.parent.exists():
        raise UserError(f"--out: output folder does not exist: {path.parent}")


def check_writer_installed(path: pathlib.Path) -> None:
    """UserError (one line, the pip command) if the writer of ``path``'s format cannot be imported."""
    try:
        import imageio  # noqa: F401

        if path.suffix.lower() == ".mp4":
            import imageio_ffmpeg  # noqa: F401
    except ImportError as err:
        raise UserError(MISSING) from err


class VideoWriter:
    """``append(frame)`` uint8 (H, W, 3) frames, then ``close()``; MP4 frames stream to ffmpeg, GIF frames are
    kept until the end (Pillow writes a GIF at once; GIFs here are short clips)."""

    def __init__(self, path: pathlib.Path, fps: int):
        import imageio.v2 as imageio

        self.path = pathlib.Path(path)
        self.fps = fps
        self.gif = self.path.suffix.lower() == ".gif"
        self._tmp = self.path.with_name(f".{self.path.stem}.{os.getpid()}.tmp{self.path.suffix}")
        self._frames = []
        self._writer = None
        if not self.gif:
            # imageio starts ffmpeg with fork + exec; Python warns about any fork in a process with JAX's threads,
            # but exec follows at once, so none of those threads' locks is ever used in the child
            warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
            # quality 7 of 10 (ffmpeg's -crf about 21): a 25 s episode at 960x360 is a few MB
            self._writer = imageio.get_writer(
                self._tmp,
                fps=fps,
                codec="libx264",
                quality=7,
                pixelformat="yuv420p",
                macro_block_size=2,
                ffmpeg_log_level="error",
            )

    def append(self, frame) -> None:
        if self.gif:
            self._frames.append(frame)
        else:
            self._writer.append_data(frame)

    def close(self) -> int:
        """Finish the file, rename it into place; returns its size in bytes."""
        if self.gif:
            from PIL import Image

            images = [Image.fromarray(f) for f in self._frames]
            images[0].save(
                self._tmp,
                format="GIF",
                save_all=True,
                append_images=images[1:],
                loop=0,
                duration=round(1000 / self.fps),
                optimize=True,
            )
        else:
            self._writer.close()
        os.replace(self._tmp, self.path)
        return self.path.stat().st_size

    def abort(self) -> None:
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception:
                pass
        self._tmp.unlink(missing_ok=True)
