"""Microscope video -> particle radius vs time (thesis Sec. 4.2.4, Appendix A.1): the pipeline.

Pipeline per frame (thesis Fig. 4.3), one module per stage::

    read (video / multi-page TIFF) -> grey                   swelling.frames
      -> edge-preserving denoise -> binarise (threshold for
         particles > 250 um, Canny edges + hole filling for
         smaller ones) -> keep the particle                  swelling.segmentation
      -> measure; radius-vs-time table                       swelling.measurement

:func:`analyse_video` chains the stages over every selected frame of one
input and returns a :class:`ParticleTrack`; :func:`write_csv` and
:func:`save_overlay` write its table and overlay images.  This module is
what :mod:`swelling.characterise` calls.  The differences from the thesis
MATLAB (Appendix A.1), the pixel size and the time origin are described in
the stage modules.

Units: times [s], frame rates [1/s], pixel sizes [um], lengths in the table
[um], areas [um^2], relative changes [%]; overlay boundaries ``(row, col)``
[px].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from runfolder.files import atomic_open

from .frames import FrameSequence, ImagingError, PixelSize, UnreadableInputError
from .measurement import measure_particle, swelling_table
from .segmentation import NoParticleError, SegmentationOptions, choose_method, segment

__all__ = ["ParticleTrack", "analyse_video", "save_overlay"]


# --------------------------------------------------------------------------- whole video


@dataclass
class ParticleTrack:
    """Measured swelling of the particle of one input.

    Attributes
    ----------
    path : Path
        Input file.
    fps : float
        Frame rate used [1/s].
    method : str
        Binarisation method used for all frames.
    pixel_size : PixelSize
    table : pandas.DataFrame
        :func:`swelling_table` of all analysed frames.
    overlays : dict
        ``{frame: (image, boundary_px)}`` of the frames kept for overlays.
    """

    path: Path
    fps: float
    method: str
    pixel_size: PixelSize
    table: pd.DataFrame
    overlays: dict = field(default_factory=dict, repr=False)


def analyse_video(
    path,
    pixel_size=None,
    magnification=None,
    fps=None,
    start_frame=0,
    frame_step=1,
    stop_frame=None,
    options=SegmentationOptions(),
    overlay_frames=("first", "last"),
):
    """Measure the particle in every selected frame of a video or TIFF stack.

    Parameters
    ----------
    path : str or Path
        Input file.
    pixel_size : PixelSize or float, optional
        Pixel size (float: isotropic, [um]); exclusive with ``magnification``.
    magnification : int, optional
        Objective magnification of the Appendix A.1 table (5, 10, 20).
    fps, start_frame, frame_step, stop_frame
        See :class:`FrameSequence`.
    options : SegmentationOptions
    overlay_frames : iterable of int or str, optional
        Frames whose image and boundary are kept in ``ParticleTrack.overlays``:
        frame numbers and/or ``"first"`` / ``"last"`` (the first / last
        analysed frame).  Default ``("first", "last")``.

    Returns
    -------
    ParticleTrack

    Raises
    ------
    UnreadableInputError, NoParticleError
        With the file name (and frame) in the message.
    ValueError
        For inconsistent pixel-size arguments.
    """
    path = Path(path)
    frames = FrameSequence(path, fps=fps, start_frame=start_frame, frame_step=frame_step, stop_frame=stop_frame)
    if (pixel_size is None) == (magnification is None):
        raise ValueError("give exactly one of pixel_size and magnification")
    if magnification is not None:
        try:
            pixel_size = PixelSize.from_magnification(magnification, frames.frame_shape)
        except ValueError as exc:
            raise ImagingError(f"{path}: {exc}") from None
    elif not isinstance(pixel_size, PixelSize):
        pixel_size = PixelSize.isotropic(pixel_size)
    wanted = {k for k in overlay_frames if not isinstance(k, str)}
    keep_first, keep_last = "first" in overlay_frames, "last" in overlay_frames
    method = None
    indices, times, measurements, overlays = [], [], [], {}
    last = None
    for frame in frames:
        if method is None:
            method = choose_method(frame.image, pixel_size, options)
        try:
            seg = segment(frame.image, options, method)
            meas = measure_particle(seg.mask, pixel_size, through_edge_pixels=method == "edges")
        except NoParticleError as exc:
            raise NoParticleError(f"{path}: frame {frame.index}: no particle found ({exc})") from None
        indices.append(frame.index)
        times.append(frame.time_s)
        measurements.append(meas)
        if frame.index in wanted or (keep_first and len(indices) == 1):
            overlays[frame.index] = (frame.image, meas.boundary_px)
        last = (frame.index, frame.image, meas.boundary_px)
    if keep_last and last is not None:
        overlays[last[0]] = (last[1], last[2])
    if not indices:
        raise UnreadableInputError(f"{path}: no frames from frame {frames.start_frame} on")
    table = swelling_table(indices, times, measurements)
    return ParticleTrack(path, frames.fps, method, pixel_size, table, overlays)


# --------------------------------------------------------------------------- output


def save_overlay(path, image, boundary_px, pixel_size=None, title=None):
    """PNG of a frame with the detected particle boundary drawn on it (matplotlib, Agg).

    Parameters
    ----------
    path : str or Path
        Output PNG (written atomically).
    image : (rows, cols) ndarray
        Grey frame.
    boundary_px : (K, 2) ndarray
        ``(row, col)`` boundary [px].
    pixel_size : PixelSize, optional
        If given, the axes are in um.
    title : str, optional
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows, cols = image.shape
    sx, sy = (pixel_size.x_um, pixel_size.y_um) if pixel_size is not None else (1.0, 1.0)
    fig = Figure(figsize=(6.0, 6.0 * (rows * sy) / (cols * sx) + 0.6), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    extent = (-0.5 * sx, (cols - 0.5) * sx, (rows - 0.5) * sy, -0.5 * sy)
    ax.imshow(image, cmap="gray", extent=extent, interpolation="nearest")
    ax.plot(boundary_px[:, 1] * sx, boundary_px[:, 0] * sy, color="red", lw=1.0)
    unit = "um" if pixel_size is not None else "px"
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png")
    return Path(path)
