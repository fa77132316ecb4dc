"""Microscope video -> particle radius vs time (thesis Sec. 4.2.4, Appendix A.1).

Pipeline per frame (thesis Fig. 4.3)::

    read (video / multi-page TIFF) -> grey -> edge-preserving denoise
      -> binarise (threshold for particles > 250 um, Canny edges + hole
         filling for smaller ones) -> keep the particle -> measure

Differences from the thesis MATLAB (Appendix A.1), on purpose:

* No hand cropping.  The particle is the largest object that does not touch
  the image border; an object of too little contrast (``min_cnr``) is
  rejected, so a blank frame raises :class:`NoParticleError`.
* Uneven illumination is removed before thresholding by dividing by a
  low-order polynomial background fitted to the pixels outside the particle
  (flat-field correction), iterated with Otsu's threshold.
* Denoising is non-local means (:func:`skimage.restoration.denoise_nl_means`)
  instead of the anisotropic diffusion of Sec. 4.2.4; the noise level is
  estimated from the median absolute deviation of neighbouring-pixel
  differences.
* The method is chosen once per video, from the equivalent diameter of the
  particle in the first analysed frame (``method="auto"``), so a particle
  that grows through ``size_threshold_um`` is not measured by two methods.
* The edge points of the centroid-to-edge distances are the vertices of the
  sub-pixel boundary (marching squares, :func:`skimage.measure.find_contours`)
  and the mean and standard deviation are weighted by boundary length, i.e.
  they are perimeter averages.  For the threshold path the boundary is the
  mask outline (between particle and background pixels); for the edge path
  it runs through the centres of the detected edge pixels, which lie on the
  intensity edge.  Unweighted edge-pixel centres (as in A.1) bias ``r_p`` by
  about -0.45 px and weight diagonal stretches less.
* The perimeter is the length of the boundary polygon simplified to a
  tolerance of one pixel (within ~0.5 % of the true perimeter of ellipses of
  20-120 px); :func:`skimage.measure.perimeter` over-estimates by 2-5 % and
  its Crofton variant supports only square pixels.
* Area, centroid and the axes of the equivalent ellipse come from the
  image moments (:func:`skimage.measure.inertia_tensor_eigvals`, the
  ``regionprops`` formulas) of a coverage image in which, for the edge path,
  the edge pixels count one half - otherwise the filled edge mask is half a
  pixel too large all round.
* Errors of the relative area and volume changes are first-order
  propagations of ``sigma_r`` and ``sigma_r0``; the A.1 expressions lack some
  squares.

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
so anisotropic pixels are handled exactly.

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
import pandas as pd
from scipy import ndimage as ndi
from skimage import color, feature, filters, measure, morphology, restoration, segmentation, util

from runfolder.files import atomic_open as atomic_write

MAGNIFICATION_FOV_UM = {5: (3206.29, 2404.72), 10: (1603.14, 1202.36), 20: (801.57, 601.18)}
"""Field of view ``(x, y)`` [um] of the full camera frame per objective magnification (Appendix A.1)."""

SENSOR_PX = (1280, 960)
"""Full camera frame ``(x, y)`` [px] of the field of view in :data:`MAGNIFICATION_FOV_UM`."""

TIFF_SUFFIXES = (".tif", ".tiff")

METHODS = ("auto", "threshold", "edges")
DENOISERS = ("nl_means", "tv", "bilateral", "gaussian", "none")


class ImagingError(Exception):
    """Base class of the errors of the image pipeline (message names the file)."""


class UnreadableInputError(ImagingError):
    """The input is missing, not a video / TIFF stack, or has no usable frames."""


class NoParticleError(ImagingError):
    """No particle was found in a frame."""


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


# --------------------------------------------------------------------------- segmentation


@dataclass(frozen=True)
class SegmentationOptions:
    """Settings of denoising, binarisation and particle selection.

    Parameters
    ----------
    method : {"auto", "threshold", "edges"}
        Binarisation: Otsu threshold of the flat-field corrected image, Canny
        edges with hole filling, or chosen by size (thesis Sec. 4.2.4).
    size_threshold_um : float
        Equivalent diameter above which ``"auto"`` thresholds [um] (250 in
        the thesis).
    dark_particle : bool
        Particle darker than the background (bright-field); False for a
        bright particle.
    denoise : {"nl_means", "tv", "bilateral", "gaussian", "none"}
        Edge-preserving denoiser.
    denoise_strength : float
        Filter strength in units of the estimated noise level: ``h`` of
        non-local means, the TV weight, the bilateral colour sigma [-].
    background_degree : int
        Degree (per axis) of the Legendre polynomial background of the
        flat-field correction; 0 disables it.
    canny_sigma : float
        Gaussian smoothing of the Canny detector [px].
    canny_thresholds : tuple of float
        Low and high hysteresis thresholds as fractions of the 99.9th
        percentile of the gradient magnitude [-].
    min_area_px : int
        Smallest accepted particle [px].
    min_cnr : float
        Smallest accepted contrast-to-noise ratio ``|mean_in - mean_ring| /
        noise`` of the particle against a ring of background around it [-].
    """

    method: str = "auto"
    size_threshold_um: float = 250.0
    dark_particle: bool = True
    denoise: str = "nl_means"
    denoise_strength: float = 0.8
    background_degree: int = 2
    canny_sigma: float = 2.0
    canny_thresholds: tuple = (0.2, 0.4)
    min_area_px: int = 30
    min_cnr: float = 4.0

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.denoise not in DENOISERS:
            raise ValueError(f"denoise must be one of {DENOISERS}, got {self.denoise!r}")
        lo, hi = self.canny_thresholds
        if not 0 < lo <= hi < 1:
            raise ValueError("canny_thresholds must satisfy 0 < low <= high < 1")


def estimate_noise(image):
    """Robust standard deviation of white noise in an image [intensity].

    Median absolute deviation of horizontal neighbour differences,
    ``1.4826 MAD / sqrt(2)``; edges are outliers and barely affect it.
    """
    d = np.diff(np.asarray(image, float), axis=1).ravel()
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))


def denoise(image, method="nl_means", strength=0.8, noise=None):
    """Edge-preserving denoising.

    Parameters
    ----------
    image : (rows, cols) ndarray of float
        Grey image.
    method : {"nl_means", "tv", "bilateral", "gaussian", "none"}
        Non-local means (5 x 5 px patches searched in an 11 x 11 px window, as
        ``imnlmfilt(..., "SearchWindowSize", 11)`` of Appendix A.1), total-variation
        (Chambolle), bilateral, Gaussian (sigma 1 px, not edge preserving) or
        nothing.
    strength : float
        Strength in units of the noise level [-].
    noise : float, optional
        Noise standard deviation [intensity]; estimated if None.

    Returns
    -------
    ndarray of float64
    """
    image = np.asarray(image, float)
    if method == "none":
        return image
    if method == "gaussian":
        return filters.gaussian(image, sigma=1.0)
    sigma = estimate_noise(image) if noise is None else float(noise)
    if sigma <= 0:
        return image
    if method == "nl_means":
        return restoration.denoise_nl_means(
            image, h=strength * sigma, sigma=sigma, patch_size=5, patch_distance=5, fast_mode=True
        )
    if method == "tv":
        return restoration.denoise_tv_chambolle(image, weight=strength * sigma)
    if method == "bilateral":
        return restoration.denoise_bilateral(image, sigma_color=2.0 * strength * sigma, sigma_spatial=2.0)
    raise ValueError(f"unknown denoise method {method!r}")


def fit_background(image, exclude, degree=2, step=2):
    """Least-squares Legendre polynomial surface through the background pixels.

    Parameters
    ----------
    image : (rows, cols) ndarray
        Grey image.
    exclude : (rows, cols) ndarray of bool
        Pixels not to fit (the particle, generously dilated).
    degree : int
        Degree per axis (tensor product, ``(degree + 1)**2`` terms).
    step : int
        Sub-sampling of the fitted pixels.

    Returns
    -------
    (rows, cols) ndarray of float64
        Background estimate.
    """
    rows, cols = image.shape
    y = np.linspace(-1.0, 1.0, rows)
    x = np.linspace(-1.0, 1.0, cols)
    keep = ~exclude[::step, ::step]
    yy, xx = np.meshgrid(y[::step], x[::step], indexing="ij")
    if keep.sum() < 4 * (degree + 1) ** 2:
        return np.full(image.shape, float(np.median(image[~exclude])) if np.any(~exclude) else float(image.mean()))
    A = np.polynomial.legendre.legvander2d(yy[keep], xx[keep], [degree, degree])
    coef, *_ = np.linalg.lstsq(A, image[::step, ::step][keep], rcond=None)
    Y, X = np.meshgrid(y, x, indexing="ij")
    return np.polynomial.legendre.legvander2d(Y, X, [degree, degree]) @ coef


def _foreground(image, dark):
    """Otsu foreground; a uniform image (nothing to threshold) has no particle."""
    lo, hi = float(np.min(image)), float(np.max(image))
    if not hi - lo > 1e-6 * max(abs(lo), abs(hi), 1e-12):
        raise NoParticleError("uniform image")
    level = filters.threshold_otsu(image)
    return image < level if dark else image > level


def threshold_mask(image, options=SegmentationOptions(), iterations=2):
    """Candidate particle pixels by Otsu's threshold after flat-field correction.

    The background (a polynomial of degree ``options.background_degree``) is
    fitted to the pixels outside the current particle candidates and divided
    out; Otsu's threshold of the corrected image gives new candidates; this
    is repeated ``iterations`` times.

    Parameters
    ----------
    image : (rows, cols) ndarray of float
        Denoised grey image.
    options : SegmentationOptions
    iterations : int
        Background / threshold refinements.

    Returns
    -------
    mask : (rows, cols) ndarray of bool
        Foreground (holes filled, specks removed by a 1 px opening).
    flat : (rows, cols) ndarray of float64
        Flat-field corrected image (``image / background``; ``image`` if
        ``options.background_degree == 0``).
    background : (rows, cols) ndarray of float64
        The fitted background (ones if not fitted).
    """
    image = np.asarray(image, float)
    flat, bg = image, np.ones_like(image)
    fg = _foreground(flat, options.dark_particle)
    if options.background_degree > 0:
        for _ in range(iterations):
            exclude = ndi.binary_dilation(fg, structure=morphology.disk(3))
            bg = fit_background(image, exclude, options.background_degree)
            bg = np.maximum(bg, 1e-3 * max(float(np.max(np.abs(bg))), 1e-12))
            flat = image / bg
            fg = _foreground(flat, options.dark_particle)
    fg = ndi.binary_fill_holes(fg)
    fg = ndi.binary_opening(fg, structure=morphology.disk(1))
    return fg, flat, bg


def edge_mask(image, options=SegmentationOptions()):
    """Candidate particle pixels from Canny edges and hole filling (thesis small-particle path).

    Parameters
    ----------
    image : (rows, cols) ndarray of float
        Denoised grey image.
    options : SegmentationOptions

    Returns
    -------
    mask : (rows, cols) ndarray of bool
        Filled closed edge contours (gaps of up to ~4 px bridged by a
        closing with a disk of radius 2 px; open edge curves removed by a
        1 px opening).
    """
    smoothed = filters.gaussian(image, sigma=options.canny_sigma)
    magnitude = np.hypot(ndi.sobel(smoothed, axis=0), ndi.sobel(smoothed, axis=1))
    ref = float(np.percentile(magnitude, 99.9))
    lo, hi = options.canny_thresholds
    edges = feature.canny(image, sigma=options.canny_sigma, low_threshold=lo * ref, high_threshold=hi * ref)
    closed = ndi.binary_closing(edges, structure=morphology.disk(2))
    filled = ndi.binary_fill_holes(closed)
    return ndi.binary_opening(filled, structure=morphology.disk(1))


def contrast_to_noise(image, mask, noise, ring_px=4):
    """``|mean(inside) - mean(ring)| / noise`` of a region [-].

    The ring is the ``ring_px`` wide band just outside the region.
    """
    ring = ndi.binary_dilation(mask, structure=morphology.disk(ring_px)) & ~mask
    if not np.any(ring) or noise <= 0:
        return np.inf
    return float(abs(image[mask].mean() - image[ring].mean()) / noise)


def select_particle(mask, image=None, noise=None, min_area_px=30, min_cnr=0.0):
    """The largest object not touching the image border.

    Parameters
    ----------
    mask : (rows, cols) ndarray of bool
        Candidate pixels.
    image : ndarray, optional
        Denoised image for the contrast check.
    noise : float, optional
        Noise level of the raw image [intensity] for the contrast check.
    min_area_px : int
        Smallest accepted object [px].
    min_cnr : float
        Smallest accepted contrast-to-noise ratio (checked if ``image`` and
        ``noise`` are given).

    Returns
    -------
    (rows, cols) ndarray of bool
        The particle.

    Raises
    ------
    NoParticleError
        If no object is left, it is too small, or its contrast is too low.
    """
    labels = segmentation.clear_border(measure.label(mask, connectivity=2))
    areas = np.bincount(labels.ravel())
    areas[0] = 0
    if areas.size < 2 or areas.max() == 0:
        raise NoParticleError("no object that does not touch the image border")
    best = int(np.argmax(areas))
    if areas[best] < min_area_px:
        raise NoParticleError(f"largest object has {areas[best]} px < min_area_px={min_area_px}")
    particle = labels == best
    if image is not None and noise is not None and min_cnr > 0:
        cnr = contrast_to_noise(image, particle, noise)
        if cnr < min_cnr:
            raise NoParticleError(f"largest object has contrast-to-noise {cnr:.2f} < min_cnr={min_cnr}")
    return particle


@dataclass(frozen=True)
class Segmentation:
    """Particle of one frame.

    Attributes
    ----------
    mask : (rows, cols) ndarray of bool
        Particle pixels.
    method : str
        ``"threshold"`` or ``"edges"``.
    denoised : (rows, cols) ndarray
        Denoised image.
    """

    mask: np.ndarray = field(repr=False)
    method: str
    denoised: np.ndarray = field(repr=False)


def segment(image, options=SegmentationOptions(), method=None, pixel_size=None):
    """Denoise, binarise and select the particle of one frame.

    Parameters
    ----------
    image : (rows, cols) ndarray of float
        Grey frame.
    options : SegmentationOptions
    method : {"threshold", "edges", "auto"}, optional
        Overrides ``options.method``.  ``"auto"`` is resolved for this frame
        by :func:`choose_method` (needs ``pixel_size``); for a video resolve
        it once on the first frame instead.
    pixel_size : PixelSize, optional
        Needed only for ``"auto"``.

    Returns
    -------
    Segmentation

    Raises
    ------
    NoParticleError
    """
    method = options.method if method is None else method
    if method == "auto":
        if pixel_size is None:
            raise ValueError("method 'auto' needs the pixel size")
        method = choose_method(image, pixel_size, options)
    noise = estimate_noise(image)
    den = denoise(image, options.denoise, options.denoise_strength, noise)
    mask = _particle_mask(den, noise, options, method)
    return Segmentation(mask, method, den)


def _particle_mask(den, noise, options, method):
    if method == "threshold":
        cand, flat, bg = threshold_mask(den, options)
        # the corrected image is in units of the background level: so is its noise
        check_noise = noise / max(float(np.median(bg[~cand])) if np.any(~cand) else float(np.median(bg)), 1e-12)
        return select_particle(cand, flat, check_noise, options.min_area_px, options.min_cnr)
    if method == "edges":
        return select_particle(edge_mask(den, options), den, noise, options.min_area_px, options.min_cnr)
    raise ValueError(f"method must be 'threshold' or 'edges', got {method!r}")


def choose_method(image, pixel_size, options=SegmentationOptions()):
    """Binarisation method for a video from its first frame (thesis Sec. 4.2.4 size rule).

    Parameters
    ----------
    image : (rows, cols) ndarray of float
        First analysed grey frame.
    pixel_size : PixelSize
    options : SegmentationOptions

    Returns
    -------
    method : str
        ``options.method`` unless it is ``"auto"``; then ``"threshold"`` if
        the equivalent diameter ``2 sqrt(A / pi)`` of the thresholded
        particle exceeds ``options.size_threshold_um`` [um], else ``"edges"``
        (also when thresholding finds nothing).
    """
    if options.method != "auto":
        return options.method
    noise = estimate_noise(image)
    den = denoise(image, options.denoise, options.denoise_strength, noise)
    try:
        mask = _particle_mask(den, noise, options, "threshold")
    except NoParticleError:
        return "edges"
    d_eq = 2.0 * np.sqrt(mask.sum() * pixel_size.area_um2 / np.pi)
    return "threshold" if d_eq > options.size_threshold_um else "edges"


# --------------------------------------------------------------------------- measurement


@dataclass(frozen=True)
class ParticleMeasurement:
    """Size and shape of the particle in one frame (physical units).

    Attributes
    ----------
    centroid_um : tuple of float
        ``(x, y)`` [um] from the image origin (top-left pixel centre).
    r_p_um : float
        Perimeter-mean centroid-to-edge distance [um].
    sigma_r_um : float
        Its perimeter-weighted standard deviation [um].
    area_um2 : float
        Area [um^2].
    perimeter_um : float
        Perimeter [um].
    major_axis_um, minor_axis_um : float
        Axis lengths of the ellipse with the same second moments [um].
    orientation_deg : float
        Angle of the major axis to the row axis (scikit-image convention) [deg].
    boundary_px : (K, 2) ndarray
        Closed boundary ``(row, col)`` [px], for overlays.
    """

    centroid_um: tuple
    r_p_um: float
    sigma_r_um: float
    area_um2: float
    perimeter_um: float
    major_axis_um: float
    minor_axis_um: float
    orientation_deg: float
    boundary_px: np.ndarray = field(repr=False)

    @property
    def circularity(self):
        """``2 sqrt(pi A) / P`` [-]: perimeter of the equal-area circle over the perimeter (S50 of Sec. 4.2.2)."""
        return 2.0 * np.sqrt(np.pi * self.area_um2) / self.perimeter_um


def particle_boundary(mask, through_edge_pixels=False):
    """Closed sub-pixel boundary of a particle mask.

    Parameters
    ----------
    mask : (rows, cols) ndarray of bool
        One particle (holes filled).
    through_edge_pixels : bool
        False: the outline between particle and background pixels.  True:
        the polygon through the centres of the particle's boundary pixels
        (for masks made by filling detected edges, whose pixels lie on the
        intensity edge).

    Returns
    -------
    (K, 2) ndarray
        ``(row, col)`` [px]; first vertex repeated at the end.
    """
    values = np.pad(mask.astype(float), 1)
    level = 0.5
    if through_edge_pixels:
        inner = np.pad(segmentation.find_boundaries(mask, mode="inner"), 1)
        values = values - 0.5 * inner
        level = 0.5 - 1e-6
    contours = measure.find_contours(values, level)
    if not contours:
        raise NoParticleError("particle has no boundary")
    return max(contours, key=len) - 1.0


def coverage_image(mask, through_edge_pixels=False):
    """Fraction of each pixel inside the particle boundary of :func:`particle_boundary` [-].

    1 inside the mask and 0 outside; with ``through_edge_pixels`` the
    boundary pixels count one half, since the boundary runs through their
    centres.  Areas and moments of this image are those of the region inside
    the boundary to within quantisation, for either boundary definition.
    """
    weights = mask.astype(float)
    if through_edge_pixels:
        weights -= 0.5 * segmentation.find_boundaries(mask, mode="inner")
    return weights


def measure_particle(mask, pixel_size, through_edge_pixels=False):
    """Centroid, radius and shape of a particle (thesis Sec. 4.2.4, A.1).

    ``r_p`` is the mean of the distances from the centroid to the boundary
    and ``sigma_r`` their standard deviation, both weighted by boundary
    length (perimeter averages).  Area, centroid and the axis lengths of the
    ellipse with the same second moments (``4 sqrt(eigenvalue)``, as
    :func:`skimage.measure.regionprops`) come from the moments of
    :func:`coverage_image` (equal to the ``regionprops`` values for a binary
    mask).  Coordinates are scaled by the pixel size before anything is
    computed, so anisotropic pixels are exact.

    Parameters
    ----------
    mask : (rows, cols) ndarray of bool
        Particle pixels.
    pixel_size : PixelSize
    through_edge_pixels : bool
        See :func:`particle_boundary` (True for the edge path).

    Returns
    -------
    ParticleMeasurement
    """
    spacing = pixel_size.spacing
    weights = coverage_image(mask, through_edge_pixels)
    cy, cx = measure.centroid(weights, spacing=spacing)
    inertia = measure.inertia_tensor(weights, spacing=spacing)
    l_major, l_minor = measure.inertia_tensor_eigvals(weights, T=inertia, spacing=spacing)
    a, b, _, c = inertia.ravel()
    orientation = 0.5 * np.arctan2(-2.0 * b, c - a)  # regionprops convention
    boundary = particle_boundary(mask, through_edge_pixels)
    pts = boundary * np.asarray(spacing)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    weight = 0.5 * (seg + np.roll(seg, 1))  # half of each adjacent segment per vertex (closed)
    dist = np.hypot(pts[:-1, 0] - cy, pts[:-1, 1] - cx)
    r_p = float(np.sum(weight * dist) / np.sum(weight))
    sigma_r = float(np.sqrt(np.sum(weight * (dist - r_p) ** 2) / np.sum(weight)))
    simple = measure.approximate_polygon(boundary, tolerance=1.0) * np.asarray(spacing)
    perimeter = float(np.sum(np.hypot(*np.diff(simple, axis=0).T)))
    return ParticleMeasurement(
        centroid_um=(float(cx), float(cy)),
        r_p_um=r_p,
        sigma_r_um=sigma_r,
        area_um2=float(weights.sum() * pixel_size.area_um2),
        perimeter_um=perimeter,
        major_axis_um=float(4.0 * np.sqrt(max(l_major, 0.0))),
        minor_axis_um=float(4.0 * np.sqrt(max(l_minor, 0.0))),
        orientation_deg=float(np.rad2deg(orientation)),
        boundary_px=boundary,
    )


# --------------------------------------------------------------------------- results table

COLUMNS = (
    "frame",
    "t_s",
    "area_um2",
    "perimeter_um",
    "major_axis_um",
    "minor_axis_um",
    "r_p_um",
    "sigma_r_um",
    "delta_r_um",
    "sigma_delta_r_um",
    "r_rel_pct",
    "sigma_r_rel_pct",
    "area_rel_pct",
    "sigma_area_rel_pct",
    "volume_rel_pct",
    "sigma_volume_rel_pct",
    "circularity",
    "centroid_x_um",
    "centroid_y_um",
    "orientation_deg",
)
"""Columns of :func:`swelling_table` (units after the last underscore; ``pct`` = %)."""


def swelling_table(frames, times, measurements):
    """Results table of Appendix A.1 (one row per frame, tidy).

    With ``r = r_p``, ``s = sigma_r`` and index 0 for the first frame:

    * ``delta_r = r - r0``, ``sigma_delta_r = sqrt(s^2 + s0^2)``
    * ``r_rel = 100 (r / r0 - 1)``, error ``100 / r0 sqrt(s^2 + (r / r0)^2 s0^2)``
    * ``area_rel = 100 ((r / r0)^2 - 1)`` (sphere surface ``4 pi r^2``),
      error ``100 sqrt((2 r s / r0^2)^2 + (2 r^2 s0 / r0^3)^2)``
    * ``volume_rel = 100 ((r / r0)^3 - 1)`` (``4/3 pi r^3``), error
      ``100 sqrt((3 r^2 s / r0^3)^2 + (3 r^3 s0 / r0^4)^2)``

    (first-order propagation of independent ``s`` and ``s0``).

    Parameters
    ----------
    frames : sequence of int
        Frame numbers.
    times : sequence of float
        Times [s].
    measurements : sequence of ParticleMeasurement

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`.
    """
    m = measurements
    r = np.array([x.r_p_um for x in m])
    s = np.array([x.sigma_r_um for x in m])
    r0, s0 = r[0], s[0]
    q = r / r0
    table = {
        "frame": np.asarray(frames, dtype=np.int64),
        "t_s": np.asarray(times, float),
        "area_um2": [x.area_um2 for x in m],
        "perimeter_um": [x.perimeter_um for x in m],
        "major_axis_um": [x.major_axis_um for x in m],
        "minor_axis_um": [x.minor_axis_um for x in m],
        "r_p_um": r,
        "sigma_r_um": s,
        "delta_r_um": r - r0,
        "sigma_delta_r_um": np.sqrt(s**2 + s0**2),
        "r_rel_pct": 100.0 * (q - 1.0),
        "sigma_r_rel_pct": 100.0 / r0 * np.sqrt(s**2 + q**2 * s0**2),
        "area_rel_pct": 100.0 * (q**2 - 1.0),
        "sigma_area_rel_pct": 100.0 * np.hypot(2 * r * s / r0**2, 2 * r**2 * s0 / r0**3),
        "volume_rel_pct": 100.0 * (q**3 - 1.0),
        "sigma_volume_rel_pct": 100.0 * np.hypot(3 * r**2 * s / r0**3, 3 * r**3 * s0 / r0**4),
        "circularity": [x.circularity for x in m],
        "centroid_x_um": [x.centroid_um[0] for x in m],
        "centroid_y_um": [x.centroid_um[1] for x in m],
        "orientation_deg": [x.orientation_deg for x in m],
    }
    return pd.DataFrame(table, columns=list(COLUMNS))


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


def write_csv(table, path):
    """Write a table as CSV atomically (temporary file, then ``os.replace``)."""
    with atomic_write(path, "w") as fh:
        table.to_csv(fh, index=False, lineterminator="\n")
    return Path(path)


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
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png")
    return Path(path)
