"""Synthetic microscope videos of one swelling particle (test helper).

A dark (or bright) ellipse on an unevenly lit, noisy background, whose two
semi-axes each follow the swelling model (thesis Eq. 4.4) with their own
initial semi-axis as ``r0`` and a common ``D`` and ``Q_max``::

    a(t) = radius(t, a0, D, q_max, rho_s),   b(t) = radius(t, b0, D, q_max, rho_s)

so fits along the semi-major and semi-minor axes (thesis Fig. 4.9) must
recover ``D`` and ``Q_max`` exactly, up to imaging errors.

The illumination is a linear gradient times a quadratic vignetting, the
particle edge is blurred by a Gaussian point-spread function (rendered
analytically with ``erfc`` of the approximate signed distance to the ellipse)
and Gaussian noise is added before quantisation to 8 bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import tifffile
from scipy.special import erfc

from swelling.model import radius

CCS = {"D": 739.75e-12, "q_max": 3.16, "rho_s": 1403.0}
"""CCS swelling properties of thesis Table 4.1-4.2 (SI units)."""


@dataclass(frozen=True)
class SyntheticParticle:
    """Geometry, optics and swelling of a synthetic video.

    Parameters
    ----------
    a0_um, b0_um : float
        Initial semi-major and semi-minor axes [um].
    D : float
        Diffusion coefficient [m^2/s].
    q_max : float
        Maximum absorption ratio [-].
    rho_s : float
        True density [kg/m^3].
    fps : float
        Frame rate [1/s]; frame ``k`` is at ``t = k / fps`` [s].
    n_frames : int
        Number of frames.
    shape : tuple of int
        Frame shape ``(rows, cols)`` [px].
    pixel_um : tuple of float
        Pixel size ``(x, y)`` [um].
    angle_deg : float
        Orientation of the major axis, anticlockwise from the x axis [deg].
    centre_px : tuple of float or None
        Particle centre ``(x, y)`` [px]; image centre if None.
    blur_px : float
        Standard deviation of the Gaussian point-spread function [px].
    background : float
        Mean background intensity [0-1].
    contrast : float
        Fractional darkening inside the particle [-] (brightening if
        ``dark=False``).
    gradient : tuple of float
        Relative illumination change across the frame in x and y [-].
    vignetting : float
        Relative illumination loss at the frame corners [-].
    noise_sd : float
        Standard deviation of the additive Gaussian noise [0-1 intensity].
    dark : bool
        Dark particle on a bright background (bright-field) if True.
    seed : int
        Seed of the noise generator.
    """

    a0_um: float = 150.0
    b0_um: float = 125.0
    D: float = CCS["D"]
    q_max: float = CCS["q_max"]
    rho_s: float = CCS["rho_s"]
    fps: float = 1.0
    n_frames: int = 60
    shape: tuple = (240, 320)
    pixel_um: tuple = (3206.29 / 1280, 2404.72 / 960)
    angle_deg: float = 25.0
    centre_px: tuple | None = None
    blur_px: float = 1.0
    background: float = 0.75
    contrast: float = 0.55
    gradient: tuple = (0.15, -0.10)
    vignetting: float = 0.25
    noise_sd: float = 0.03
    dark: bool = True
    seed: int = 0

    @property
    def times(self):
        """Frame times [s]."""
        return np.arange(self.n_frames) / self.fps

    def semi_axes_um(self, t=None):
        """True semi-axes ``(a, b)`` [um] at times ``t`` [s] (Eq. 4.4 per axis)."""
        t = self.times if t is None else np.asarray(t, float)
        a = radius(t, self.a0_um * 1e-6, self.D, self.q_max, self.rho_s) * 1e6
        b = radius(t, self.b0_um * 1e-6, self.D, self.q_max, self.rho_s) * 1e6
        return a, b

    def frames(self):
        """Render all frames.

        Returns
        -------
        (n_frames, rows, cols) ndarray of uint8
            The video.
        """
        rows, cols = self.shape
        px, py = self.pixel_um
        cx, cy = self.centre_px if self.centre_px is not None else ((cols - 1) / 2, (rows - 1) / 2)
        yy, xx = np.mgrid[0:rows, 0:cols].astype(float)
        # illumination: linear gradient x quadratic vignetting (normalised coordinates)
        xn = (xx - (cols - 1) / 2) / ((cols - 1) / 2)
        yn = (yy - (rows - 1) / 2) / ((rows - 1) / 2)
        light = self.background * (1 + self.gradient[0] * xn / 2 + self.gradient[1] * yn / 2)
        light = light * (1 - self.vignetting * (xn**2 + yn**2) / 2)
        # physical coordinates in the particle frame [um]
        phi = np.deg2rad(self.angle_deg)
        dx, dy = (xx - cx) * px, -(yy - cy) * py  # y up, so angle is anticlockwise on screen
        u = dx * np.cos(phi) + dy * np.sin(phi)
        v = -dx * np.sin(phi) + dy * np.cos(phi)
        a, b = self.semi_axes_um()
        a, b = a[:, None, None], b[:, None, None]
        f = np.sqrt((u / a) ** 2 + (v / b) ** 2)
        grad = np.sqrt((u / a**2) ** 2 + (v / b**2) ** 2) / np.maximum(f, 1e-12)
        dist_um = (f - 1.0) / np.maximum(grad, 1e-12)  # signed distance to the edge (first order)
        sigma_um = self.blur_px * np.sqrt(px * py)
        coverage = 0.5 * erfc(dist_um / (np.sqrt(2.0) * sigma_um))
        sign = -1.0 if self.dark else 1.0
        img = light * (1 + sign * self.contrast * coverage)
        rng = np.random.default_rng(self.seed)
        img = img + rng.normal(0.0, self.noise_sd, img.shape)
        return np.clip(np.round(img * 255), 0, 255).astype(np.uint8)


def write_mp4(path, frames, fps, crf=8):
    """Write grey frames as an H.264 MP4 through imageio-ffmpeg.

    Parameters
    ----------
    path : str or Path
        Output file.
    frames : (N, rows, cols) ndarray of uint8
        Video; rows and cols should be multiples of 16.
    fps : float
        Frame rate [1/s].
    crf : int
        x264 constant rate factor (0 lossless, 8 visually lossless).
    """
    with imageio.get_writer(
        str(path),
        format="FFMPEG",
        fps=fps,
        codec="libx264",
        quality=None,
        macro_block_size=16,
        output_params=["-crf", str(crf), "-preset", "veryfast"],
        ffmpeg_log_level="error",
    ) as writer:
        for frame in frames:
            writer.append_data(frame)
    return Path(path)


def write_tiff(path, frames):
    """Write frames as a multi-page TIFF (one page per frame)."""
    tifffile.imwrite(str(path), np.asarray(frames), photometric="minisblack")
    return Path(path)
