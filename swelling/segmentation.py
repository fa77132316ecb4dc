"""Segmentation stage of the video pipeline: the particle pixels of one grey frame.

Pipeline per frame (thesis Sec. 4.2.4, Fig. 4.3)::

    grey frame -> edge-preserving denoise
      -> binarise (threshold for particles > 250 um, Canny edges + hole
         filling for smaller ones) -> keep the particle

:func:`segment` does it for one frame and returns the particle mask;
:func:`choose_method` picks the binarisation of a video from its first
frame.  Second stage of :mod:`swelling.imaging`: its input is a grey frame of
:mod:`swelling.frames`, its output a boolean mask for
:mod:`swelling.measurement`.

Units: intensities and noise levels are in the grey-level scale of the input
frame; filter sizes, areas and ring widths are in pixels [px] / [px^2]; the
size threshold of the method choice is an equivalent diameter [um] (needs the
pixel size); contrast-to-noise ratios and strengths are dimensionless [-].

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
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage as ndi
from skimage import feature, filters, measure, morphology, restoration, segmentation

from .frames import ImagingError

METHODS = ("auto", "threshold", "edges")
DENOISERS = ("nl_means", "tv", "bilateral", "gaussian", "none")


class NoParticleError(ImagingError):
    """No particle was found in a frame."""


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
