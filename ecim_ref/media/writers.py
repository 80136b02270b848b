"""Video files from frames: GIF through Pillow, MP4 through imageio + imageio-ffmpeg; and the one
line that says how to get offscreen rendering (`GL_HINT`: printable when importing video.py,
MuJoCo's GL backend, is what failed).

Not part of the paper; video.py renders the frames, this writes them. numpy
only at import; the writer's package is imported when a writer is opened, and
a missing one is `WriterMissing` with a one-line install hint. Each file is
written to a temporary name beside it and renamed when closed, so an
interrupted recording never leaves a half-written video.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

GL_HINT = ("offscreen rendering needs EGL or OSMesa; on Debian/Ubuntu: `apt-get install -y libegl1 libgl1-mesa-dri` "
           "(EGL, the default), or `apt-get install -y libosmesa6` and run with MUJOCO_GL=osmesa")
"""Printed when no GL backend loads."""

VIDEO_HINT = "MP4 needs imageio and imageio-ffmpeg: pip install 'ecim_ref[video]' (or write a .gif: needs only Pillow)"
GIF_HINT = "GIF needs Pillow: pip install pillow (or pip install 'ecim_ref[video]')"


class WriterMissing(RuntimeError):
    """The package that writes the requested video format is not installed."""


class _GifWriter:
    """Frames collected, then written with one shared palette (small, no flicker)."""

    def __init__(self, path: Path, fps: float, colors: int = 96):
        try:
            from PIL import Image  # noqa: F401
        except ImportError:
            raise WriterMissing(GIF_HINT) from None
        self.path, self.fps, self.colors, self.frames = Path(path), fps, colors, []

    def append(self, frame: np.ndarray) -> None:
        self.frames.append(np.ascontiguousarray(frame))

    def close(self) -> None:
        from PIL import Image
        if not self.frames:
            raise ValueError("no frames to write")
        pick = self.frames[:: max(1, len(self.frames) // 8)][:8]
        pal = Image.fromarray(np.concatenate(pick, axis=0)).quantize(self.colors, method=Image.Quantize.MEDIANCUT)
        ims = [Image.fromarray(f).quantize(palette=pal, dither=Image.Dither.NONE) for f in self.frames]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        ims[0].save(tmp, format="GIF", save_all=True, append_images=ims[1:], loop=0,
                    duration=int(round(1000.0 / self.fps)), optimize=False, disposal=1)
        os.replace(tmp, self.path)


class _Mp4Writer:
    def __init__(self, path: Path, fps: float):
        try:
            import imageio.v2 as iio
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise WriterMissing(VIDEO_HINT) from None
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.path.with_name(self.path.stem + ".tmp" + self.path.suffix)
        self.w = iio.get_writer(self.tmp, fps=fps, codec="libx264", quality=7, macro_block_size=2,
                                ffmpeg_log_level="error", pixelformat="yuv420p")

    def append(self, frame: np.ndarray) -> None:
        self.w.append_data(frame)

    def close(self) -> None:
        self.w.close()
        os.replace(self.tmp, self.path)


def open_writer(path, fps: float, colors: int = 96):
    """A writer for `path`: .gif (Pillow) or .mp4 (imageio-ffmpeg); .append(frame), .close()."""
    suffix = Path(path).suffix.lower()
    if suffix == ".gif":
        return _GifWriter(Path(path), fps, colors)
    if suffix == ".mp4":
        return _Mp4Writer(Path(path), fps)
    raise ValueError(f"unknown video format {suffix!r}: write a .gif or an .mp4")


def default_video_suffix() -> str:
    """.mp4 when imageio-ffmpeg is installed, else .gif."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
        return ".mp4"
    except ImportError:
        return ".gif"
