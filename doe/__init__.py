"""Virtual design of experiments (thesis section 6.2.3, Table 6.3, section 6.3.4, Figure 6.10).

Pure Python (no ``import yade``): a TOML spec (:mod:`doe.spec`) expands into points, each an
ordered list of YADE jobs (compaction with a pressure search for the target porosity,
:mod:`doe.pressure`, then disintegration with ``z`` from :mod:`doe.zfactor`);
:mod:`doe.sweep` runs them on a backend (:mod:`doe.backends`: Dask, yade-batch, threads),
skipping completed points and recording failures, and collects ``results.csv``
(:mod:`doe.collect`), the Figure 6.10 maps (:mod:`doe.maps`) and a report page
(:mod:`doe.report`).  Command line: ``python -m doe run|collect|tables|expand``; see ``docs/doe.md``.
"""

from .spec import DoESpec, load_spec  # noqa: F401
from .sweep import Job, Point, collect, expand, run_point, run_sweep  # noqa: F401
