"""Measures of a tablet shared by the YADE drivers and the analysis: swelling curves and their maximum,
voxel porosity inside the tablet, THz probes, fragments.

Pure numpy/scipy, importable inside YADE (no porespy, no matplotlib).
"""
