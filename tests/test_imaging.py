"""Image pipeline of single-particle swelling videos (swelling.imaging, thesis Sec. 4.2.4 / A.1)."""

import os

import numpy as np
import pandas as pd
import pytest
from skimage import draw

from runfolder.files import atomic_open, write_csv
from swelling import frames, imaging, measurement, segmentation
from swelling.frames import FrameSequence, PixelSize, UnreadableInputError
from swelling.segmentation import NoParticleError, SegmentationOptions
from testdata.synthetic_video import SyntheticParticle, write_mp4, write_tiff

PX5 = (3206.29 / 1280, 2404.72 / 960)
PX10 = (1603.14 / 1280, 1202.36 / 960)


def large(**kw):
    """CCS-like particle > 250 um at 5x (threshold path)."""
    base = dict(a0_um=150, b0_um=125, fps=1.0, n_frames=1, pixel_um=PX5, seed=11)
    return SyntheticParticle(**{**base, **kw})


def small(**kw):
    """CCS-like particle < 250 um at 10x (edge path)."""
    base = dict(a0_um=65, b0_um=50, fps=4.0, n_frames=1, pixel_um=PX10, angle_deg=-35, seed=12)
    return SyntheticParticle(**{**base, **kw})


# --------------------------------------------------------------------------- pixel size


def test_pixel_size_from_magnification_table():
    for mag, (fx, fy) in frames.MAGNIFICATION_FOV_UM.items():
        p = PixelSize.from_magnification(mag)
        assert p.x_um == pytest.approx(fx / 1280) and p.y_um == pytest.approx(fy / 960)
    p10 = PixelSize.from_magnification(10, frame_shape=(240, 320))  # a crop keeps the sensor pixel
    assert p10.x_um == pytest.approx(1.252453125) and p10.y_um == pytest.approx(1.252458333)
    assert p10.x_um != p10.y_um  # anisotropic, as the table implies
    assert p10.spacing == (p10.y_um, p10.x_um)
    with pytest.raises(ValueError, match="larger than"):
        PixelSize.from_magnification(10, frame_shape=(1080, 1920))
    with pytest.raises(ValueError, match="unknown magnification"):
        PixelSize.from_magnification(40)
    with pytest.raises(ValueError):
        PixelSize.isotropic(0.0)


# --------------------------------------------------------------------------- reading


def test_mp4_round_trip(tmp_path):
    p = small(n_frames=6)
    frames = p.frames()
    path = write_mp4(tmp_path / "v.mp4", frames, p.fps)
    seq = FrameSequence(path)
    assert seq.kind == "video" and seq.fps == pytest.approx(4.0) and seq.frame_shape == (240, 320)
    got = list(seq)
    assert [f.index for f in got] == list(range(6))
    assert [f.time_s for f in got] == pytest.approx(np.arange(6) / 4.0)
    back = np.stack([f.image for f in got])
    assert back.shape == frames.shape and back.dtype == np.float64
    # high-quality H.264: mean codec error well below one grey level
    assert np.mean(np.abs(back * 255 - frames)) < 1.0


def test_tiff_stack_frame_selection(tmp_path):
    frames = small(n_frames=10).frames()
    path = write_tiff(tmp_path / "s.tif", frames)
    seq = FrameSequence(path, fps=2.0, start_frame=2, frame_step=3, stop_frame=9)
    got = list(seq)
    assert [f.index for f in got] == [2, 5, 8]
    assert [f.time_s for f in got] == pytest.approx([0.0, 1.5, 3.0])
    np.testing.assert_allclose(got[1].image, frames[5] / 255.0)
    with pytest.raises(UnreadableInputError, match="frame rate"):
        FrameSequence(path)
    with pytest.raises(UnreadableInputError, match="start frame 10"):
        FrameSequence(path, fps=1.0, start_frame=10)


def test_to_gray_handles_rgb_rgba_and_float():
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 1] = 255
    g = frames.to_gray(rgb)
    assert g.shape == (4, 5) and g.max() == pytest.approx(0.7154, abs=1e-3)
    assert frames.to_gray(np.dstack([rgb, np.full((4, 5), 7, np.uint8)])).shape == (4, 5)
    assert frames.to_gray(np.full((3, 3), 0.25)).max() == 0.25
    with pytest.raises(ValueError):
        frames.to_gray(np.zeros((2, 3, 4, 5)))


@pytest.mark.parametrize("content, name", [(b"not a video at all" * 50, "bad.mp4"), (b"II*\x00garbage", "bad.tif")])
def test_unreadable_input_raises_with_file_name(tmp_path, content, name):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(UnreadableInputError, match=name):
        FrameSequence(path, fps=1.0)
    with pytest.raises(UnreadableInputError, match="no such file"):
        FrameSequence(tmp_path / "missing.mp4")


# --------------------------------------------------------------------------- measurement


def test_measure_ellipse_with_anisotropic_pixels():
    px = PixelSize(1.0, 1.5)  # exaggerated anisotropy
    a_um, b_um = 80.0, 45.0  # semi-axes along x and y
    mask = np.zeros((200, 260), bool)
    rr, cc = draw.ellipse(100.3, 130.6, b_um / px.y_um, a_um / px.x_um, shape=mask.shape)
    mask[rr, cc] = True
    m = measurement.measure_particle(mask, px)
    th = np.linspace(0, 2 * np.pi, 20001)[:-1]
    ds = np.hypot(a_um * np.sin(th), b_um * np.cos(th))  # arc-length element
    r_mean = np.sum(np.hypot(a_um * np.cos(th), b_um * np.sin(th)) * ds) / ds.sum()
    perimeter = ds.mean() * 2 * np.pi
    assert m.area_um2 == pytest.approx(np.pi * a_um * b_um, rel=0.01)
    assert m.major_axis_um == pytest.approx(2 * a_um, rel=0.01)
    assert m.minor_axis_um == pytest.approx(2 * b_um, rel=0.01)
    assert m.r_p_um == pytest.approx(r_mean, abs=0.5)
    assert m.perimeter_um == pytest.approx(perimeter, rel=0.01)
    assert m.centroid_um == pytest.approx((130.6 * px.x_um, 100.3 * px.y_um), abs=0.5)
    assert 0.9 < m.circularity <= 1.0
    assert m.sigma_r_um > 5  # an ellipse is far from a circle


def truth_axes(p, t=0.0):
    a, b = p.semi_axes_um([t])
    return 2 * a[0], 2 * b[0]


def test_threshold_path_under_strong_uneven_illumination():
    p = large(vignetting=0.45, gradient=(0.35, -0.25))
    img = p.frames()[0] / 255.0
    px = PixelSize(*p.pixel_um)
    assert segmentation.choose_method(img, px) == "threshold"
    seg = segmentation.segment(img, SegmentationOptions(), "threshold")
    m = measurement.measure_particle(seg.mask, px)
    major, minor = truth_axes(p)
    assert m.major_axis_um == pytest.approx(major, abs=px.x_um)
    assert m.minor_axis_um == pytest.approx(minor, abs=px.x_um)
    assert m.centroid_um == pytest.approx((159.5 * px.x_um, 119.5 * px.y_um), abs=px.x_um)


def test_edge_path_for_small_particles():
    p = small()
    img = p.frames()[0] / 255.0
    px = PixelSize(*p.pixel_um)
    assert segmentation.choose_method(img, px) == "edges"
    seg = segmentation.segment(img, SegmentationOptions(), "edges")
    m = measurement.measure_particle(seg.mask, px, through_edge_pixels=True)
    major, minor = truth_axes(p)
    assert m.major_axis_um == pytest.approx(major, abs=px.x_um)
    assert m.minor_axis_um == pytest.approx(minor, abs=px.x_um)
    # the size switch and the method override
    assert segmentation.choose_method(img, px, SegmentationOptions(size_threshold_um=50.0)) == "threshold"
    assert segmentation.choose_method(img, px, SegmentationOptions(method="threshold")) == "threshold"
    forced = measurement.measure_particle(segmentation.segment(img, SegmentationOptions(), "threshold").mask, px)
    assert forced.major_axis_um == pytest.approx(major, abs=2 * px.x_um)


@pytest.mark.parametrize("denoiser", segmentation.DENOISERS)
def test_every_denoiser_gives_the_particle(denoiser):
    p = large()
    img = p.frames()[0] / 255.0
    px = PixelSize(*p.pixel_um)
    m = measurement.measure_particle(
        segmentation.segment(img, SegmentationOptions(denoise=denoiser), "threshold").mask, px
    )
    assert m.major_axis_um == pytest.approx(truth_axes(p)[0], abs=px.x_um)


def test_bright_particle_option():
    p = large(dark=False, background=0.3, contrast=1.5)
    img = p.frames()[0] / 255.0
    px = PixelSize(*p.pixel_um)
    opts = SegmentationOptions(dark_particle=False, method="threshold")
    m = measurement.measure_particle(segmentation.segment(img, opts).mask, px)
    assert m.major_axis_um == pytest.approx(truth_axes(p)[0], abs=px.x_um)


@pytest.mark.parametrize("method", ["auto", "threshold", "edges"])
@pytest.mark.parametrize("uniform", [False, True])
def test_blank_frames_raise_no_particle(tmp_path, method, uniform):
    # uneven illumination and noise but no particle, or perfectly uniform frames
    frames = np.full((2, 240, 320), 200, np.uint8) if uniform else large(contrast=0.0, n_frames=2).frames()
    path = write_tiff(tmp_path / "blank.tif", frames)
    with pytest.raises(NoParticleError, match=r"blank\.tif: frame 0: no particle found"):
        imaging.analyse_video(path, magnification=5, fps=1.0, options=SegmentationOptions(method=method))


def test_particle_touching_the_border_is_not_taken():
    p = large(centre_px=(20.0, 120.0))  # cut by the left border
    img = p.frames()[0] / 255.0
    with pytest.raises(NoParticleError, match="border"):
        segmentation.segment(img, SegmentationOptions(), "threshold")


# --------------------------------------------------------------------------- video -> table


@pytest.fixture(scope="module")
def short_track(tmp_path_factory):
    p = small(n_frames=8)
    path = write_tiff(tmp_path_factory.mktemp("track") / "small.tif", p.frames())
    return p, imaging.analyse_video(path, magnification=10, fps=p.fps, overlay_frames=("first", 3, "last"))


def test_table_columns_units_and_error_propagation(short_track):
    p, track = short_track
    t = track.table
    assert track.method == "edges"
    assert list(t.columns) == list(measurement.COLUMNS)
    for col in (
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
        "area_rel_pct",
        "volume_rel_pct",
    ):
        assert col in t.columns
    r, s = t["r_p_um"].to_numpy(), t["sigma_r_um"].to_numpy()
    r0, s0 = r[0], s[0]
    assert t["delta_r_um"].iloc[0] == 0.0
    np.testing.assert_allclose(t["delta_r_um"], r - r0)
    np.testing.assert_allclose(t["sigma_delta_r_um"], np.hypot(s, s0))
    np.testing.assert_allclose(t["volume_rel_pct"], 100 * ((r / r0) ** 3 - 1))
    # first-order propagation: compare with finite differences of V(r)/V(r0)
    h = 1e-6
    dv_dr = 100 * (((r + h) / r0) ** 3 - ((r - h) / r0) ** 3) / (2 * h)
    dv_dr0 = 100 * ((r / (r0 + h)) ** 3 - (r / (r0 - h)) ** 3) / (2 * h)
    np.testing.assert_allclose(t["sigma_volume_rel_pct"], np.hypot(dv_dr * s, dv_dr0 * s0), rtol=1e-5)
    da_dr = 100 * (((r + h) / r0) ** 2 - ((r - h) / r0) ** 2) / (2 * h)
    da_dr0 = 100 * ((r / (r0 + h)) ** 2 - (r / (r0 - h)) ** 2) / (2 * h)
    np.testing.assert_allclose(t["sigma_area_rel_pct"], np.hypot(da_dr * s, da_dr0 * s0), rtol=1e-5)
    # the particle grows and the axes follow Eq. 4.4 per axis
    a, b = p.semi_axes_um(t["t_s"].to_numpy())
    assert np.all(np.diff(t["r_p_um"]) > 0)
    np.testing.assert_allclose(t["major_axis_um"] / t["minor_axis_um"], a / b, rtol=0.02)
    assert sorted(track.overlays) == [0, 3, 7]


def test_write_csv_is_atomic(tmp_path, short_track):
    _, track = short_track
    out = tmp_path / "radius.csv"
    write_csv(out, track.table)
    back = pd.read_csv(out)
    assert list(back.columns) == list(measurement.COLUMNS)
    np.testing.assert_allclose(back["r_p_um"], track.table["r_p_um"])
    before = out.read_bytes()
    with pytest.raises(RuntimeError):
        with atomic_open(out, "w") as fh:
            fh.write("partial")
            raise RuntimeError("boom")
    assert out.read_bytes() == before  # the old file survives a failed write
    assert os.listdir(tmp_path) == ["radius.csv"]  # no temporary files left


def test_overlay_png(tmp_path, short_track):
    _, track = short_track
    frame, (image, boundary) = sorted(track.overlays.items())[-1]
    out = imaging.save_overlay(tmp_path / "o.png", image, boundary, track.pixel_size, title=f"frame {frame}")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
