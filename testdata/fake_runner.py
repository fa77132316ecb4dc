"""A stand-in for the YADE runner: writes plausible run folders in milliseconds (tests, dry runs).

``FakeRunner`` has the runner signature of :func:`doe.runner.run_point`.  Compactions get a
porosity from a Heckel law ``ln(1/eps) = k P + A`` (optionally with noise); disintegrations
get a manifest and a ``timeseries.csv``.  A job fails (exit code 3, a log line) when its
``formulation`` or ``state`` contains ``fail_marker``.  It is picklable, so Dask workers
can run it.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from runfolder.manifest import load_manifest


@dataclass
class FakeRunner:
    """Fake ``yade -x`` runs.

    Attributes
    ----------
    k, A : float
        The Heckel law of the fake compactions [1/Pa], [-].
    noise : float
        Amplitude of a deterministic porosity perturbation [-].
    fail_marker : str
        Substring of a parameter value that makes a job fail.
    delay : float
        Seconds each job takes.
    calls_file : str or None
        File to which every call is appended as a JSON line (to count runs across processes).
    """

    k: float = 4.7e-9
    A: float = 0.95
    noise: float = 0.0
    fail_marker: str = "FAIL"
    delay: float = 0.0
    calls_file: str | None = None

    def __call__(self, script, params, workdir, threads=1, timeout=None) -> int:
        workdir = Path(workdir)
        workdir.mkdir(parents=True, exist_ok=True)
        out = Path(params["out"])
        if self.calls_file:
            with open(self.calls_file, "a") as fh:
                fh.write(json.dumps({"script": script, "out": str(out), "pressure": params.get("pressure")}) + "\n")
        if self.delay:
            time.sleep(self.delay)
        log = workdir / "yade.out"
        if any(self.fail_marker in str(v) for v in params.values()):
            log.write_text("fake yade: broken on purpose\nERROR: parameter marked to fail\n")
            return 3
        out.mkdir(parents=True, exist_ok=True)
        if script == "compact.py":
            p = params["pressure"]
            eps = math.exp(-(self.k * p + self.A)) + self.noise * math.sin(p / 7e6)
            res = {
                "porosity_voxel_final": eps,
                "porosity_cylinder_final": eps,
                "tablet_height_m": 1e-3,
                "tablet_radius_m": 1e-3,
            }
            man = {"kind": "compaction", "parameters": dict(params), "results": res, "wall_s": self.delay}
        else:
            comp = load_manifest(Path(params["state"]), required=True)
            eps = comp["results"]["porosity_voxel_final"]
            t_end = float(params.get("end_time", 10.0))
            rows = ["time_s,released_fraction,mean_pore_radius_m,swelling_m"]
            for i in range(11):
                t = t_end * i / 10
                rows.append(
                    f"{t},{min(1.0, t / t_end * (0.5 + eps))},"
                    f"{2e-5 * (1 - 0.3 * math.sin(math.pi * i / 10))},{1e-5 * i}"
                )
            (out / "timeseries.csv").write_text("\n".join(rows) + "\n")
            res = {
                "eps0": eps,
                "h0_m": 1e-3,
                "t_max_s": t_end * (1 - eps),
                "t_star_max": 0.1 / (eps + params["z"]),
                "swelling_max_m": 1e-4,
                "released_fraction_final": 0.5 + eps,
                "time_to_50pct_released_s": None,
                "stop_reason": "end_time",
            }
            man = {"kind": "disintegration", "parameters": dict(params), "results": res, "wall_s": self.delay}
        (out / "manifest.json").write_text(json.dumps(man))
        log.write_text("fake yade: ok\n")
        return 0
