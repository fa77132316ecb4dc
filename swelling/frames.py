"""Input stage of the video pipeline: grey frames, their times and the pixel size.

Reads a microscope video (imageio / ffmpeg) or a multi-page TIFF stack
(tifffile) lazily, frame by frame, as grey images (:class:`FrameSequence`,
:func:`to_gray`), gives every analysed frame its time, and holds the pixel
size of the thesis microscope (:class:`PixelSize`, Appendix A.1).  First stage
of :mod:`swelling.imaging`; it also defines the base error of the pipeline,
:class:`ImagingError`, and the error of unreadable inputs.

Units: times [s], frame rates [1/s], pixel sizes and fields of view [um],
pixel areas [um^2], frame shapes and frame numbers [px] / [-]; grey levels
are float64 in [0, 1] for integer input and keep their scale for float input.

Pixel size
----------
The magnification table of Appendix A.1 gives the field of view of the
1280 x 960 px camera frame; the pixel size is that field of view divided by
1280 (x) and 960 (y), so it differs slightly between the axes
(:class:`PixelSize` carries both).  It is a property of the optics and the
sensor, so it is used unchanged for cropped frames (the usual case) - a frame
larger than 1280 x 960 px along either axis cannot come from that camera and
raises :class:`ValueError`; a binned or resampled export needs an explicit
pixel size.  (For 20x the A.1.2 script took the area per pixel from the 10x
field of view but the radius from 801.57 x 601.18 um; the latter is used.)
All lengths are measured in physical coordinates - moments with
``spacing=(y, x)``, boundary coordinates scaled before distances are taken -
so anisotropic pixels are handled exactly (:mod:`swelling.measurement`).

Time origin
-----------
``t = (frame - start_frame) / fps`` [s]: ``t = 0`` is the first analysed
frame, whose particle radius is the dry radius ``r_p,0``.  Choose
``start_frame`` as the frame in which the liquid reaches the particle.  The
frame rate of a video is its container metadata (ffmpeg's stream rate);
TIFF stacks need it given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from skimage import color, util

MAGNIFICATION_FOV_UM = {5: (3206.29, 2404.72), 10: (1603.14, 1202.36), 20: (801.57, 601.18)}
"""Field of view ``(x, y)`` [um] of the full camera frame per objective magnification (Appendix A.1)."""

SENSOR_PX = (1280, 960)
"""Full camera frame ``(x, y)`` [px] of the field of view in :data:`MAGNIFICATION_FOV_UM`."""

TIFF_SUFFIXES = (".tif", ".tiff")


class ImagingError(Exception):
    """Base class of the errors of the image pipeline (message names the file)."""


class UnreadableInputError(ImagingError):
    """The input is missing, not a video / TIFF stack, or has no usable frames."""


# --------------------------------------------------------------------------- pixel size


@dataclass(frozen=True)
class PixelSize:
    """Physical size of one pixel.

    Parameters
    ----------
    x_um, y_um : float
        Pixel width (along columns) and height (along rows) [um].
    """

    x_um: float
    y_um: float

    def __post_init__(self):
        if not (np.isfinite(self.x_um) and np.isfinite(self.y_um) and self.x_um > 0 and self.y_um > 0):
            raise ValueError(f"pixel size must be positive, got {self.x_um!r} x {self.y_um!r} um")

    @classmethod
    def isotropic(cls, size_um):
        """Square pixels of side ``size_um`` [um]."""
        return cls(float(size_um), float(size_um))

    @classmethod
    def from_magnification(cls, magnification, frame_shape=None):
        """Pixel size of the thesis microscope (Appendix A.1 field of view / 1280 x 960 px).

        Parameters
        ----------
        magnification : int
            Objective magnification: 5, 10 or 20.
        frame_shape : tuple of int, optional
            ``(rows, cols)`` of the analysed frames [px]; checked to fit in
            the 1280 x 960 px sensor (crops keep the sensor's pixel size).

        Returns
        -------
        PixelSize
        """
        try:
            fov_x, fov_y = MAGNIFICATION_FOV_UM[int(magnification)]
        except (KeyError, ValueError, TypeError):
            raise ValueError(
                f"unknown magnification {magnification!r}; known: {sorted(MAGNIFICATION_FOV_UM)} "
                "(or give the pixel size explicitly)"
            ) from None
        if frame_shape is not None:
            rows, cols = frame_shape[:2]
            if cols > SENSOR_PX[0] or rows > SENSOR_PX[1]:
                raise ValueError(
                    f"frame of {cols} x {rows} px is larger than the {SENSOR_PX[0]} x {SENSOR_PX[1]} px "
                    "camera frame of the magnification table; give the pixel size explicitly"
                )
        return cls(fov_x / SENSOR_PX[0], fov_y / SENSOR_PX[1])

    @property
    def spacing(self):
        """``(row, col)`` spacing [um], the order used by scikit-image."""
        return (self.y_um, self.x_um)

    @property
    def area_um2(self):
        """Pixel area [um^2]."""
        return self.x_um * self.y_um


# --------------------------------------------------------------------------- reading


def to_gray(frame):
    """Grey-level image as float64 in [0, 1] (integer input) or unchanged scale (float input).

    Parameters
    ----------
    frame : ndarray
        ``(rows, cols)``, ``(rows, cols, 1)``, RGB ``(rows, cols, 3)`` or RGBA
        ``(rows, cols, 4)`` (alpha ignored).

    Returns
    -------
    (rows, cols) ndarray of float64
    """
    frame = np.asarray(frame)
    if frame.ndim == 3 and frame.shape[-1] == 1:
        frame = frame[..., 0]
    if frame.ndim == 3 and frame.shape[-1] in (3, 4):
        frame = color.rgb2gray(util.img_as_float(frame[..., :3]))
    elif frame.ndim != 2:
        raise ValueError(f"cannot interpret an array of shape {frame.shape} as a grey or RGB frame")
    return util.img_as_float(frame).astype(np.float64, copy=False)


@dataclass(frozen=True)
class Frame:
    """One analysed frame.

    Attributes
    ----------
    index : int
        Frame number in the file (0-based).
    time_s : float
        ``(index - start_frame) / fps`` [s].
    image : (rows, cols) ndarray of float64
        Grey image.
    """

    index: int
    time_s: float
    image: np.ndarray = field(repr=False)


class FrameSequence:
    """Lazily read frames of a video (imageio / ffmpeg) or a multi-page TIFF stack (tifffile).

    Parameters
    ----------
    path : str or Path
        Video file (any container ffmpeg reads) or TIFF stack (one page per
        frame, or an ImageJ/OME series whose leading axes are time).
    fps : float, optional
        Frame rate [1/s]; required for TIFF stacks, overrides the video
        metadata otherwise.
    start_frame : int
        First analysed frame (0-based); it defines ``t = 0``.
    frame_step : int
        Analyse every ``frame_step``-th frame.
    stop_frame : int, optional
        Stop before this frame (exclusive).

    Attributes
    ----------
    fps : float
        Frame rate used [1/s].
    frame_shape : tuple of int
        ``(rows, cols)`` of a frame [px], from the file metadata.
    kind : str
        ``"video"`` or ``"tiff"`` (by file suffix ``.tif`` / ``.tiff``).

    Raises
    ------
    UnreadableInputError
        If the file is missing, is not a readable video / TIFF, has no
        frame rate, or (TIFF) has no frame in the selected range.  A video
        whose selected range is empty yields no frames.
    """

    def __init__(self, path, fps=None, start_frame=0, frame_step=1, stop_frame=None):
        self.path = Path(path)
        self.start_frame = int(start_frame)
        self.frame_step = int(frame_step)
        self.stop_frame = None if stop_frame is None else int(stop_frame)
        if self.start_frame < 0 or self.frame_step < 1:
            raise ValueError("start_frame must be >= 0 and frame_step >= 1")
        if self.stop_frame is not None and self.stop_frame <= self.start_frame:
            raise ValueError("stop_frame must be larger than start_frame")
        if not self.path.is_file():
            raise UnreadableInputError(f"{self.path}: no such file")
        self.kind = "tiff" if self.path.suffix.lower() in TIFF_SUFFIXES else "video"
        meta_fps, self.frame_shape = self._probe()
        self.fps = float(fps) if fps is not None else meta_fps
        if self.fps is None or not np.isfinite(self.fps) or self.fps <= 0:
            what = (
                "a TIFF stack carries no frame rate: give it (--fps)"
                if self.kind == "tiff"
                else "no frame rate in the video metadata: give it (--fps)"
            )
            raise UnreadableInputError(f"{self.path}: {what}")

    def _probe(self):
        """Read the metadata only: ``(fps [1/s] or None, (rows, cols))``."""
        if self.kind == "tiff":
            import tifffile

            try:
                with tifffile.TiffFile(self.path) as tif:
                    series = tif.series[0]
                    n_frames, shape, axes = len(series), series.shape, series.axes
            except Exception as exc:  # tifffile raises many types for corrupt files
                raise UnreadableInputError(f"{self.path}: not a readable TIFF stack ({exc})") from None
            frame_shape = tuple(shape[-3:-1]) if axes.endswith("S") else tuple(shape[-2:])
            if n_frames <= self.start_frame:
                raise UnreadableInputError(
                    f"{self.path}: {n_frames} frame(s), none from start frame {self.start_frame} on"
                )
            return None, frame_shape
        import imageio.v2 as imageio

        try:
            with imageio.get_reader(self.path, format="FFMPEG") as reader:
                meta = reader.get_meta_data()
        except Exception as exc:  # imageio / ffmpeg raise OSError, RuntimeError, ...
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise UnreadableInputError(f"{self.path}: not a readable video ({msg})") from None
        fps = meta.get("fps")
        cols, rows = meta.get("size", (0, 0))
        return (None if fps is None else float(fps)), (int(rows), int(cols))

    def _selected(self, index):
        return index >= self.start_frame and (index - self.start_frame) % self.frame_step == 0

    def _raw(self) -> Iterator[tuple[int, np.ndarray]]:
        stop = self.stop_frame
        if self.kind == "tiff":
            import tifffile

            with tifffile.TiffFile(self.path) as tif:
                series = tif.series[0]
                n = len(series) if stop is None else min(len(series), stop)
                for index in range(self.start_frame, n, self.frame_step):
                    yield index, series.asarray(key=index)
            return
        import imageio.v2 as imageio

        try:
            with imageio.get_reader(self.path, format="FFMPEG") as reader:
                for index, data in enumerate(reader):
                    if stop is not None and index >= stop:
                        break
                    if self._selected(index):
                        yield index, data
        except (OSError, RuntimeError) as exc:
            raise UnreadableInputError(f"{self.path}: decoding failed ({str(exc).splitlines()[0]})") from None

    def __iter__(self) -> Iterator[Frame]:
        for index, data in self._raw():
            try:
                image = to_gray(data)
            except ValueError as exc:
                raise UnreadableInputError(f"{self.path}: frame {index}: {exc}") from None
            yield Frame(index, (index - self.start_frame) / self.fps, image)
