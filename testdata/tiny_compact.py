"""The tiny thesis compact two YADE tests pin results on: PH101 + 5 % CCS, 220 spheres in a 0.25 mm die."""

THESIS_TINY = {
    "formulation": "PH101_CCS5",
    "n_particles": {"PH101": 190, "CCS": 30},
    "die_radius": 0.25e-3,
    "seed": 7,
    "voxel_box_shrink_d50": 0.5,
    "curve_voxel_resolution": 0,
}
"""compact.py parameters (add ``out``); tests/data holds what they gave."""
