"""Re-measure a finished compaction run's tablet porosity from its saved state (no simulation).

``yade -n -x yade_scripts/measure_compact.py`` with the ``run`` parameter (a
compaction run folder) loads ``state.*``, measures the tablet as
``compact.py`` now does (:func:`yade_scripts.bridge.tablet_porosity`, with the
run's own box shrink and voxel resolution) and writes ``remeasure.json`` in the
folder.  The compaction benchmark uses it so that both schedules' tablets are
measured by the same code, whichever code version ran them.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.realpath(sys.argv[0]))))

import json  # noqa: E402
from pathlib import Path  # noqa: E402

from yade import O, utils  # noqa: E402

import params  # noqa: E402
from disintegration.config import find_state_file  # noqa: E402
from runfolder.files import write_json  # noqa: E402
from runfolder.manifest import git_commit, load_manifest  # noqa: E402
from yade_scripts.bridge import sphere_ids, tablet_porosity  # noqa: E402

utils.readParamsFromTable(noTableOk=True, run="")
from yade.params import table  # noqa: E402

run = Path(table.run)
man_path = run / "manifest.json"
state = find_state_file(run) if run.is_dir() else None
if not man_path.exists() or state is None:
    print(
        f"ERROR: run = {str(run)!r}: not a finished compaction run folder (needs manifest.json and state.*)",
        file=sys.stderr,
    )
    sys.exit(2)
man = load_manifest(run, required=True)
p = man["parameters"]
form = params.load_formulation(p["formulation"])
d50 = params.main_d50(form)
O.load(str(state))
res = tablet_porosity(sphere_ids(), d50, p["voxel_box_shrink_d50"], p["voxel_resolution"])
res.update(state_file=state.name, measured_by_commit=git_commit(), run_commit=man["git_commit"])
write_json(run / "remeasure.json", res)
print(json.dumps(res))
