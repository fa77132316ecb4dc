"""Virtual design of experiments (thesis section 6.2.3, Table 6.3, section 6.3.4, Figure 6.10).

Pure Python (no ``import yade``): a TOML spec (:mod:`doe.spec`) expands into points
(:mod:`doe.points`), each an ordered list of YADE jobs (compaction with a pressure search for
the target porosity, :mod:`doe.pressure`, then disintegration with ``z`` from :mod:`doe.zfactor`);
:mod:`doe.sweep` runs them on a backend (:mod:`doe.backends`: Dask, yade-batch, threads), one
point at a time per slot (:mod:`doe.runner`), skipping completed points and recording failures
(:mod:`doe.state`), and collects ``results.csv``
(:mod:`doe.collect`), the Figure 6.10 maps (:mod:`doe.maps`) and a report page
(:mod:`doe.report`).  Command line: ``python -m doe run|collect|tables|expand``; see ``docs/doe.md``.
"""

from .points import Job, Point, expand  # noqa: F401
from .runner import run_point  # noqa: F401
from .spec import DoESpec, load_spec  # noqa: F401
from .sweep import collect, run_sweep  # noqa: F401
