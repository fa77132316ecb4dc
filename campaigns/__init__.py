"""Campaigns and demos above the libraries: the validation against the thesis, the Luding calibration,
``make demo``.  They plan runs, launch YADE (``launch``), reuse finished runs and render docs/validation.
"""
