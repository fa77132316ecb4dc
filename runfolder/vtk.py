"""Particles as VTK XML PolyData (``.vtp``) and a ``.pvd`` collection with physical times, for ParaView.

Pure numpy and the standard library: the disintegration writes what it knows per particle (dry radius,
swelling ratio, wet flag, material) beside what the DEM has, which YADE's exporter cannot.  In ParaView,
open ``vtk/particles.pvd`` (its time steps are the physical times of the snapshots) and apply a Glyph
filter scaled by ``radius_m`` to see spheres.  The material names are a string array in the field data
(``material_names``); ``material_index`` points into it.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from .files import write_text

_TYPES = {"f": "Float64", "i": "Int64", "u": "UInt8", "b": "UInt8"}


def _array(name: str, values) -> str:
    a = np.asarray(values)
    kind = _TYPES.get(a.dtype.kind)
    if kind is None:
        raise TypeError(f"{name}: cannot write dtype {a.dtype} to VTK")
    comps = 1 if a.ndim == 1 else a.shape[1]
    flat = a.astype(np.uint8 if a.dtype.kind == "b" else a.dtype).reshape(-1)
    text = " ".join(repr(float(v)) if kind == "Float64" else str(int(v)) for v in flat)
    return (
        f'<DataArray type="{kind}" Name={quoteattr(name)} NumberOfComponents="{comps}" format="ascii">'
        f"{text}</DataArray>"
    )


def write_particles(path, positions, point_data: dict, field_strings: dict | None = None) -> Path:
    """Write ``positions`` (N, 3) [m] as vertices with ``point_data`` arrays ((N,) or (N, k)), atomically.

    ``field_strings``: named lists of strings stored as field data (e.g. the material names).
    """
    pos = np.asarray(positions, float).reshape(-1, 3)
    n = len(pos)
    for name, v in point_data.items():
        if len(np.asarray(v)) != n:
            raise ValueError(f"{name}: {len(np.asarray(v))} values for {n} particles")
    fields = ""
    if field_strings:
        parts = []
        for name, strings in field_strings.items():
            parts.append(
                f'<Array type="String" Name={quoteattr(name)} NumberOfTuples="{len(strings)}" format="ascii">'
                + " ".join(escape(str(s)) for s in strings)
                + "</Array>"
            )
        fields = "<FieldData>" + "".join(parts) + "</FieldData>"
    xml = (
        '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">\n<PolyData>\n'
        + fields
        + f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">\n'
        + "<Points>"
        + _array("position_m", pos)
        + "</Points>\n<PointData>"
        + "".join(_array(k, v) for k, v in point_data.items())
        + "</PointData>\n<Verts>"
        + _array("connectivity", np.arange(n, dtype=np.int64))
        + _array("offsets", np.arange(1, n + 1, dtype=np.int64))
        + "</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n"
    )
    return write_text(path, xml)


def write_collection(path, entries) -> Path:
    """A ``.pvd`` collection of ``(time [s], file relative to the .pvd)`` entries, atomically."""
    rows = "".join(
        f'<DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(str(f))}/>\n' for t, f in entries
    )
    xml = (
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n<Collection>\n'
        + rows
        + "</Collection>\n</VTKFile>\n"
    )
    return write_text(path, xml)
