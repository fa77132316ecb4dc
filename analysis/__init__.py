"""Analysis of simulated tablets: pore sizes, PS/PS0, PoreSpy maps, run summaries, figures, reports.

Pure Python (numpy, scipy, pandas, porespy, matplotlib), no YADE; runs in a
separate process on exported run folders (porespy cannot be imported inside YADE).
The measures it shares with the drivers (curves, voxels, probes, fragments) are in ``measures/``.
"""
