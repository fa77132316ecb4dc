"""Characterise single-particle swelling from microscope videos (thesis Ch. 4).

Usage::

    python -m swelling.characterise INPUT... --magnification 10 --material CCS --out DIR

Each INPUT (a video or a multi-page TIFF stack) shows one particle swelling
from its first analysed frame on (``t = 0``, the dry radius ``r0``).  The
particle is measured in every analysed frame (:mod:`swelling.imaging`) and
thesis Eq. 4.4 is fitted (:mod:`swelling.fitting`) to its mean radius
``r_p`` and to its semi-minor and semi-major axes, per particle and jointly
over all inputs (shared ``D`` / ``Q_max``, own ``r0``).

Outputs in DIR (each written atomically)::

    radius.csv          per-frame table of all inputs (column ``particle``)
    fit.json            joint fit (D [m^2/s], q_max, 95 % intervals, rmse [m]),
                        the same under "minor" / "major", replicate mean / sd
                        under "replicates", per-particle fits under "particles"
    material.toml       [material.NAME] entry for the parameter library
    delta_r.png         delta r vs t with the fits
    delta_r_axes.png    the same for the semi-minor and semi-major axes
    overlay_<particle>_<frame>.png   detected boundary on chosen frames

Material properties: with ``--material NAME`` the true density (and
``Q_max`` for ``--fit D``) default to ``params.load_material(NAME)`` of the
project's parameter library; ``--density`` / ``--q-max`` override them and
are required when the library or the name is unavailable.

Errors (unreadable input, no particle, a fit that does not converge, missing
material data) print one line naming the file and the problem and exit with
status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from runfolder.files import atomic_open, write_csv

from . import fitting, frames, imaging, segmentation
from .model import RHO_WATER

EXIT_ERROR = 2
TOOL = "swelling.characterise"


class CharacterisationError(Exception):
    """A user-facing error of the characterisation (reported without traceback, exit status 2)."""


# --------------------------------------------------------------------------- material library


@dataclass(frozen=True)
class LibraryMaterial:
    """Values of a material of the parameter library (SI; None when absent).

    ``true_density`` and ``q_max`` are defaults of the fit, ``d50`` of the
    material entry; all four are reported in ``fit.json`` for comparison.

    Attributes
    ----------
    true_density : float or None
        [kg/m^3].
    q_max : float or None
        [-].
    diffusivity : float or None
        [m^2/s].
    d50 : float or None
        [m].
    """

    true_density: float | None = None
    q_max: float | None = None
    diffusivity: float | None = None
    d50: float | None = None


def _si_value(record, attr):
    value = getattr(record, attr, None)
    if value is None and isinstance(record, dict):
        value = record.get(attr)
    value = getattr(value, "value", value)
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def library_material(name):
    """Look a material up in the project's parameter library.

    Parameters
    ----------
    name : str
        Material name for ``params.load_material``.

    Returns
    -------
    material : LibraryMaterial or None
        None if the library is not importable, has no ``load_material`` or
        does not know ``name``.
    reason : str
        Why it is None (empty otherwise).
    """
    try:
        import params
    except ImportError as exc:
        return None, f"parameter library not importable ({exc})"
    loader = getattr(params, "load_material", None)
    if loader is None:
        return None, "parameter library has no load_material"
    try:
        record = loader(name)
    except Exception as exc:  # the library's own error for unknown names, I/O, parse errors
        return None, f"material {name!r} not found in the parameter library ({type(exc).__name__}: {exc})"
    return LibraryMaterial(*(_si_value(record, a) for a in ("true_density", "q_max", "diffusivity", "d50"))), ""


# --------------------------------------------------------------------------- command line


def _positive(kind):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
        return value

    return parse


def _non_negative_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def build_parser():
    """Argument parser of ``python -m swelling.characterise``."""
    p = argparse.ArgumentParser(
        prog="python -m swelling.characterise",
        description="Measure single-particle swelling in microscope videos and fit thesis Eq. 4.4 (D, Q_max).",
    )
    add = p.add_argument
    add("inputs", nargs="+", type=Path, metavar="INPUT", help="video file or multi-page TIFF stack, one particle each")
    add("--out", required=True, type=Path, metavar="DIR", help="output directory")
    scale = p.add_mutually_exclusive_group(required=True)
    scale.add_argument(
        "--magnification", type=int, choices=sorted(frames.MAGNIFICATION_FOV_UM),
        help="objective magnification (pixel size from the Appendix A.1 table)",
    )  # fmt: skip
    scale.add_argument("--pixel-size", type=_positive(float), metavar="UM", help="isotropic pixel size [um]")
    add("--fps", type=_positive(float), help="frame rate [1/s]; required for TIFF stacks, overrides video metadata")
    add("--start-frame", type=_non_negative_int, default=0, help="first analysed frame, t = 0 (default 0)")
    add("--frame-step", type=_positive(int), default=1, help="analyse every N-th frame (default 1)")
    add("--stop-frame", type=_positive(int), help="stop before this frame")
    add("--material", metavar="NAME", help="material of the parameter library (density / q_max defaults)")
    add("--name", metavar="ENTRY", help="name of the material.toml entry (default NAME_fit)")
    add("--fit", choices=("D", "D,q_max"), default="D,q_max", metavar="D|D,q_max",
        help="fitted parameters: D with Q_max fixed, or both (default D,q_max)")  # fmt: skip
    add("--q-max", type=_positive(float), help="fixed Q_max [-] for --fit D")
    add("--density", type=_positive(float), metavar="KG_M3", help="true density of the dry particle [kg/m^3]")
    add("--liquid-density", type=_positive(float), default=RHO_WATER, metavar="KG_M3",
        help="liquid density [kg/m^3] (default 1000)")  # fmt: skip
    add("--method", choices=segmentation.METHODS, default="auto",
        help="binarisation (default auto: threshold above --size-threshold, else edges)")  # fmt: skip
    add("--size-threshold", type=_positive(float), default=250.0, metavar="UM",
        help="equivalent diameter above which auto thresholds [um] (default 250)")  # fmt: skip
    add("--bright-particle", action="store_true", help="particle brighter than the background")
    add("--denoise", choices=segmentation.DENOISERS, default="nl_means", help="denoising filter (default nl_means)")
    add("--overlay-frames", default="first,last", metavar="LIST",
        help="comma-separated frame numbers, 'first', 'last', or 'none' (default first,last)")  # fmt: skip
    return p


def _overlay_selection(text):
    """``--overlay-frames`` -> tuple of frame numbers and "first" / "last"."""
    items = [s.strip() for s in text.split(",") if s.strip()]
    if items == ["none"]:
        return ()
    out = []
    for item in items:
        if item in ("first", "last"):
            out.append(item)
            continue
        try:
            out.append(int(item))
        except ValueError:
            raise CharacterisationError(f"--overlay-frames: not a frame number: {item!r}") from None
    return tuple(out)


def _particle_names(paths):
    names, seen = [], {}
    for path in paths:
        stem = path.stem
        seen[stem] = seen.get(stem, 0) + 1
        names.append(stem if seen[stem] == 1 else f"{stem}_{seen[stem]}")
    return names


# --------------------------------------------------------------------------- plots


def _draw_fits(ax, tracks, names, fits, key, joint, title):
    """Measured delta r [um] vs t [s] of every particle with its own fit (solid) and the joint fit (dashed)."""
    for k, (track, name, fit) in enumerate(zip(tracks, names, fits)):
        t = track.table["t_s"].to_numpy()
        r = _radius_column(track.table, key)
        tt = np.linspace(0.0, t.max(), 200)
        ax.plot(t, (r - r[0]) * 1e6, "o", ms=3, color=f"C{k % 10}", label=name)
        ax.plot(tt, fit.delta_r(tt) * 1e6, "-", color=f"C{k % 10}", lw=1.2)
        if len(tracks) > 1:
            label = "joint fit" if k == 0 else None
            ax.plot(tt, joint.delta_r(tt, joint.r0[k]) * 1e6, "--", color="k", lw=0.8, label=label)
    q = f"{joint.q_max:.3g}" + (" (fitted)" if "q_max" in joint.fitted else " (fixed)")
    ax.set_title(f"{title}: D = {joint.D * 1e12:.4g} um^2/s, Q_max = {q}", fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"delta {key} [um]")
    ax.legend(fontsize=7)


def _save_fit_plots(out, tracks, names, per, joint):
    """``delta_r.png`` (r_p) and ``delta_r_axes.png`` (semi-minor, semi-major), written atomically."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = {
        "delta_r.png": [("r_p", "r_p")],
        "delta_r_axes.png": [("minor", "semi-minor axis"), ("major", "semi-major axis")],
    }
    for filename, keys in panels.items():
        fig = Figure(figsize=(5.6 * len(keys), 4.2), dpi=120)
        FigureCanvasAgg(fig)
        for j, (key, title) in enumerate(keys):
            _draw_fits(fig.add_subplot(1, len(keys), j + 1), tracks, names, per[key], key, joint[key], title)
        fig.tight_layout()
        with atomic_open(out / filename, "wb") as fh:
            fig.savefig(fh, format="png")


def _radius_column(table, key):
    """Radius [m] of a fit target: ``r_p``, ``minor`` (semi-minor) or ``major`` (semi-major)."""
    if key == "r_p":
        return table["r_p_um"].to_numpy() * 1e-6
    return table[f"{key}_axis_um"].to_numpy() * 0.5e-6


# --------------------------------------------------------------------------- run


def _fit_or_fail(curves, rho_s, q_max, rho_w, what):
    try:
        return fitting.fit_swelling_joint(curves, rho_s, q_max=q_max, rho_w=rho_w)
    except fitting.FitError as exc:
        raise CharacterisationError(f"{what}: {exc}") from None


@dataclass(frozen=True)
class MaterialInputs:
    """Material data of a run: true density and (for ``--fit D``) the fixed ``Q_max``, with sources."""

    rho_s: float
    rho_s_source: str
    q_max: float | None
    q_max_source: str
    d50: float | None
    d50_source: str | None
    library: LibraryMaterial | None = None


def resolve_material(args):
    """Density / ``Q_max`` / ``d50`` from the command line, else from the parameter library.

    Raises
    ------
    CharacterisationError
        If the density (or, for ``--fit D``, ``Q_max``) is neither given nor
        in the library.
    """
    lib, reason = (None, "no --material given")
    if args.material:
        lib, reason = library_material(args.material)
    missing = reason or f"material {args.material!r} has no {{}} in the parameter library"
    if args.density is not None:
        rho_s, rho_s_source = args.density, "given (--density)"
    elif lib is not None and lib.true_density is not None:
        rho_s, rho_s_source = lib.true_density, f"parameter library: {args.material}.true_density"
    else:
        raise CharacterisationError(f"no true density: {missing.format('true_density')}; give --density [kg/m^3]")
    if args.fit == "D,q_max":
        if args.q_max is not None:
            raise CharacterisationError("--q-max fixes Q_max: use it with --fit D")
        q_max, q_source = None, "fitted"
    elif args.q_max is not None:
        q_max, q_source = args.q_max, "given (--q-max)"
    elif lib is not None and lib.q_max is not None:
        q_max, q_source = lib.q_max, f"parameter library: {args.material}.q_max"
    else:
        raise CharacterisationError(f"--fit D needs Q_max: {missing.format('q_max')}; give --q-max")
    if q_max is not None and not q_max > 1:
        raise CharacterisationError(f"fixed Q_max must be > 1, got {q_max}")
    has_d50 = lib is not None and lib.d50 is not None
    return MaterialInputs(
        rho_s=float(rho_s),
        rho_s_source=rho_s_source,
        q_max=None if q_max is None else float(q_max),
        q_max_source=q_source,
        d50=lib.d50 if has_d50 else None,
        d50_source=f"parameter library: {args.material}.d50" if has_d50 else None,
        library=lib,
    )


def measure_inputs(args, options, overlay_frames):
    """:func:`swelling.imaging.analyse_video` of every input (errors name the file)."""
    tracks = []
    for path in args.inputs:
        try:
            track = imaging.analyse_video(
                path,
                pixel_size=args.pixel_size,
                magnification=args.magnification,
                fps=args.fps,
                start_frame=args.start_frame,
                frame_step=args.frame_step,
                stop_frame=args.stop_frame,
                options=options,
                overlay_frames=overlay_frames,
            )
        except frames.ImagingError as exc:
            raise CharacterisationError(str(exc)) from None
        missing = {k for k in overlay_frames if not isinstance(k, str)} - set(track.overlays)
        if missing:
            print(f"{TOOL}: warning: {path}: overlay frame(s) {sorted(missing)} not analysed", file=sys.stderr)
        tracks.append(track)
    return tracks


TARGETS = ("r_p", "minor", "major")
"""Fitted radii: mean radius and semi-minor / semi-major axes (thesis Fig. 4.9)."""


def fit_tracks(paths, tracks, material, rho_w):
    """Per-particle and joint fits of every target.

    Returns
    -------
    per : dict
        ``{target: [SwellingFit per particle]}``.
    joint : dict
        ``{target: SwellingFit}`` with shared ``D`` / ``Q_max``.
    """
    per = {key: [] for key in TARGETS}
    for path, track in zip(paths, tracks):
        t = track.table["t_s"].to_numpy()
        for key in TARGETS:
            curve = [(t, _radius_column(track.table, key))]
            per[key].append(_fit_or_fail(curve, material.rho_s, material.q_max, rho_w, f"{path}: fit of {key}"))
    joint = {}
    for key in TARGETS:
        curves = [(tr.table["t_s"].to_numpy(), _radius_column(tr.table, key)) for tr in tracks]
        what = f"{', '.join(map(str, paths))}: joint fit of {key}"
        joint[key] = _fit_or_fail(curves, material.rho_s, material.q_max, rho_w, what)
    return per, joint


def build_report(args, names, tracks, material, per, joint, entry_name):
    """Content of ``fit.json`` (SI units)."""
    particles = []
    for k, (path, name, track) in enumerate(zip(args.inputs, names, tracks)):
        particles.append(
            {
                "particle": name,
                "file": str(path),
                "fps": track.fps,
                "pixel_size_um": [track.pixel_size.x_um, track.pixel_size.y_um],
                "method": track.method,
                "start_frame": args.start_frame,
                "frame_step": args.frame_step,
                "n_frames": int(len(track.table)),
                "circularity0": float(track.table["circularity"].iloc[0]),
                **per["r_p"][k].to_dict(),
                "minor": per["minor"][k].to_dict(),
                "major": per["major"][k].to_dict(),
            }
        )
    return {
        "tool": TOOL,
        "inputs": [str(p) for p in args.inputs],
        "material": args.material,
        "entry": entry_name,
        "units": {
            "D": "m^2/s",
            "q_max": "1",
            "rmse": "m",
            "r0": "m",
            "delta_r_max": "m",
            "rho_s": "kg/m^3",
            "rho_w": "kg/m^3",
            "fps": "1/s",
            "pixel_size_um": "um",
        },  # fmt: skip
        "time_origin": f"t = 0 at the first analysed frame (start frame {args.start_frame}); r0 = radius there",
        "ci": "95 % Wald intervals on ln D and ln(q_max - 1), Student t with dof = n_points - n_parameters",
        "joint": "top-level, minor and major: one D (and q_max) for all particles, each with its own r0",
        "rho_s_source": material.rho_s_source,
        "q_max_source": material.q_max_source,
        "library": None if material.library is None else asdict(material.library),
        **joint["r_p"].to_dict(),
        "minor": joint["minor"].to_dict(),
        "major": joint["major"].to_dict(),
        "replicates": {key: fitting.replicate_summary(per[key]).to_dict() for key in TARGETS},
        "particles": particles,
    }


def run(args):
    """Run the characterisation for parsed arguments; returns the ``fit.json`` content.

    Raises
    ------
    CharacterisationError
        With a message naming the file and the problem.
    """
    material = resolve_material(args)
    if args.stop_frame is not None and args.stop_frame <= args.start_frame:
        raise CharacterisationError("--stop-frame must be larger than --start-frame")
    options = segmentation.SegmentationOptions(
        method=args.method,
        size_threshold_um=args.size_threshold,
        dark_particle=not args.bright_particle,
        denoise=args.denoise,
    )
    overlay_frames = _overlay_selection(args.overlay_frames)
    names = _particle_names(args.inputs)
    tracks = measure_inputs(args, options, overlay_frames)
    per, joint = fit_tracks(args.inputs, tracks, material, args.liquid_density)

    # everything is computed before the first file is written
    entry_name = args.name or f"{args.material or 'particle'}_fit"
    report = build_report(args, names, tracks, material, per, joint, entry_name)
    radius = pd.concat(
        [tr.table.assign(particle=name)[["particle", *tr.table.columns]] for tr, name in zip(tracks, names)],
        ignore_index=True,
    )
    files = [p.name for p in args.inputs]
    quantities = fitting.characterised_material(
        per["r_p"],
        inputs=files,
        s50=float(np.mean([tr.table["circularity"].iloc[0] for tr in tracks])),
        rho_s_source=material.rho_s_source,
        q_max_source=material.q_max_source,
        d50=material.d50,
        d50_source=material.d50_source,
        tool=TOOL,
    )
    description = f"{args.material or 'particle'} characterised from {', '.join(files)} by {TOOL}"
    toml_text = fitting.material_toml(entry_name, description, quantities)

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "radius.csv", radius)
        with atomic_open(out / "fit.json", "w") as fh:
            json.dump(report, fh, indent=2, allow_nan=False)
            fh.write("\n")
        with atomic_open(out / "material.toml", "w") as fh:
            fh.write(toml_text)
        _save_fit_plots(out, tracks, names, per, joint)
        for name, track in zip(names, tracks):
            for frame, (image, boundary) in sorted(track.overlays.items()):
                t = float(track.table.loc[track.table["frame"] == frame, "t_s"].iloc[0])
                imaging.save_overlay(
                    out / f"overlay_{name}_{frame:05d}.png", image, boundary, track.pixel_size,
                    title=f"{name} frame {frame}, t = {t:.3g} s ({track.method})",
                )  # fmt: skip
    except OSError as exc:
        raise CharacterisationError(f"{out}: cannot write outputs ({exc})") from None
    return report


def _print_summary(report, stream=sys.stdout):
    def line(label, d):
        q = f"{d['q_max']:.4g}"
        if d.get("q_max_ci95"):
            q += f" [{d['q_max_ci95'][0]:.4g}, {d['q_max_ci95'][1]:.4g}]"
        ci = d["D_ci95"]
        return (
            f"{label:>10}: D = {d['D'] * 1e12:.4g} um^2/s [{ci[0] * 1e12:.4g}, {ci[1] * 1e12:.4g}], "
            f"Q_max = {q}, RMSE = {d['rmse'] * 1e6:.3g} um"
        )

    for p in report["particles"]:
        print(line(p["particle"], p), file=stream)
    if len(report["particles"]) > 1:
        print(line("joint", report), file=stream)
    for key in ("minor", "major"):
        print(line(key, report[key]), file=stream)


def main(argv=None):
    """Entry point; returns the exit status (0, or 2 on errors)."""
    args = build_parser().parse_args(argv)
    try:
        report = run(args)
    except CharacterisationError as exc:
        print(f"{TOOL}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    _print_summary(report)
    print(f"{TOOL}: wrote {args.out}", file=sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
