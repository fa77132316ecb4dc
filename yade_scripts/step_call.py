"""Benchmark kernel: the wall time of a relaxation chunk run by ``O.run(n, True)`` against ``n`` ``O.step()`` calls.

``yade -n -j THREADS -x yade_scripts/step_call.py`` with the parameters ``run`` (a finished compaction run
folder), ``out`` (the JSON to write), ``chunk`` (DEM steps per call, the relaxation's ``relax_chunk``) and
``chunks`` (calls per style).  It loads the compact as the disintegration does (punches and die removed, its
engines, its DEM step), then alternates blocks of ``chunk``-step calls of the two styles so that both see the
same packing and the same machine load, and writes the wall time per DEM step of each.  Nothing is swollen:
this is the cost of the call, not of the physics.  ``python -m benchmarks.step_call`` drives it.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.realpath(sys.argv[0]))))

import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from yade import O, utils  # noqa: E402

import params  # noqa: E402
from disintegration.config import DEFAULTS, find_state_file  # noqa: E402
from runfolder.files import write_json  # noqa: E402
from yade_scripts.yade_engine import build_engines, load_scene  # noqa: E402

utils.readParamsFromTable(noTableOk=True, run="", out="", chunk=25, chunks=40)
from yade.params import table  # noqa: E402

state = find_state_file(Path(table.run)) if Path(table.run).is_dir() else None
if state is None or not table.out or table.chunk < 1 or table.chunks < 2:
    print(
        f"ERROR: step_call parameters: run = {table.run!r} (a finished compaction folder), out = {table.out!r} "
        f"(required), chunk = {table.chunk} (>= 1), chunks = {table.chunks} (>= 2)",
        file=sys.stderr,
    )
    sys.exit(2)
load_scene(str(state), fresh=True)
build_engines(DEFAULTS["relax_damping"], params.load_dem().contact_detection)
kp = max(float(m.kp) for m in O.materials if hasattr(m, "kp"))
masses = [b.state.mass for b in O.bodies if b is not None and b.dynamic]
O.dt = DEFAULTS["dt_safety"] * math.sqrt(min(masses) / kp)
O.run(4 * int(table.chunk), True)  # collider and contacts settled before timing


def by_run(n):
    O.run(n, True)


def by_step(n):
    for _ in range(n):
        O.step()


wall = {"run": 0.0, "step": 0.0}
block = max(1, int(table.chunks) // 10)
done = 0
while done < int(table.chunks):
    for name, call in (("run", by_run), ("step", by_step)):
        t0 = time.perf_counter()
        for _ in range(block):
            call(int(table.chunk))
        wall[name] += time.perf_counter() - t0
    done += block
steps = done * int(table.chunk)
write_json(
    table.out,
    {
        "spheres": len(masses),
        "threads": O.numThreads,
        "chunk": int(table.chunk),
        "calls_per_style": done,
        "ms_per_step_run": 1e3 * wall["run"] / steps,
        "ms_per_step_step": 1e3 * wall["step"] / steps,
        "ms_per_call_overhead": 1e3 * (wall["run"] - wall["step"]) / done,
    },
)
print(f"done: {len(masses)} spheres, {steps} steps per style")
