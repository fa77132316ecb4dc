"""Installation check: a 20-sphere Luding scene that uses the project's pure modules inside YADE.

Run from any directory::

    yade -n -x yade_scripts/check_install.py [OUT.json]

It builds 20 PH101 spheres with the Luding law (parameters from ``params/``),
lets them settle in a box, swells the top sphere with ``swelling`` (radius,
mass x f^3, inertia x f^5), evaluates a liquid front with ``liquid``, and
writes a JSON summary (default ``runs/check_install/result.json``).  Exit
status 0 means YADE, numpy < 2 and the project modules work together.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.realpath(sys.argv[0]))))

import math  # noqa: E402

import numpy as np  # noqa: E402
import yade.config  # noqa: E402
from yade import O, utils  # noqa: E402
from yade.wrapper import (  # noqa: E402
    Bo1_Sphere_Aabb,
    Bo1_Wall_Aabb,
    ForceResetter,
    Ig2_Sphere_Sphere_ScGeom,
    Ig2_Wall_Sphere_ScGeom,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_LudingMat_LudingMat_LudingPhys,
    Law2_ScGeom_LudingPhys_Basic,
    LudingMat,
    NewtonIntegrator,
    Sphere,
)

import liquid  # noqa: E402
import params  # noqa: E402
import swelling  # noqa: E402
from runfolder.files import write_json  # noqa: E402

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join("runs", "check_install", "result.json")

mat = params.load_material("PH101")
dem = params.load_dem()
lud = dem.luding
luding = LudingMat(
    k1=lud.k1,
    kp=lud.kp,
    kc=lud.kc_over_k1 * lud.k1,
    ks=lud.ks_over_k1 * lud.k1,
    PhiF=lud.phi_f,
    G0=lud.g0,
    frictionAngle=mat.friction_angle,
    density=mat.true_density,
)
mid = O.materials.append(luding)

r = mat.r50
rng = np.random.default_rng(7)
centres = [(x * 1.999 * r, y * 1.999 * r, (z + 0.5) * 1.999 * r) for z in range(5) for y in range(2) for x in range(2)]
for c in centres:
    jitter = rng.uniform(-1e-4, 1e-4, 3) * r
    O.bodies.append(utils.sphere(tuple(np.add(c, jitter)), r, material=mid))
lo, hi = (-1.2 * r, -1.2 * r, -0.01 * r), (3.3 * r, 3.3 * r, 12 * r)
for axis in range(3):
    for side, pos in ((-1, lo[axis]), (1, hi[axis])):
        center = [0.0, 0.0, 0.0]
        center[axis] = pos
        O.bodies.append(utils.wall(center, axis=axis, sense=-side, material=mid))

O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()], verletDist=0.0),
    InteractionLoop(
        [Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()],
        [Ip2_LudingMat_LudingMat_LudingPhys()],
        [Law2_ScGeom_LudingPhys_Basic()],
    ),
    NewtonIntegrator(damping=0.5, gravity=(0, 0, -9.81)),
]
m_min = 4.0 / 3.0 * math.pi * r**3 * mat.true_density
O.dt = 0.2 * math.sqrt(m_min / lud.kp)
O.run(3000, True)

spheres = [b for b in O.bodies if isinstance(b.shape, Sphere)]
top = max(spheres, key=lambda b: b.state.pos[2])
r0 = top.shape.radius
r_new = float(swelling.radius(1.0, r0, mat.diffusivity, mat.q_max, mat.true_density, params.water_density()))
f = float(swelling.growth_factor(r0, r_new))
m_before, i_before = top.state.mass, top.state.inertia[0]
top.shape.radius = r_new
top.state.mass = float(swelling.scale_mass(m_before, f))
top.state.inertia = tuple(float(v) for v in swelling.scale_inertia(np.array(top.state.inertia), f))
O.step()  # the collider runs every step (verletDist=0), so contacts made by growth alone appear now
grown_contacts = sum(1 for i in O.interactions if i.isReal and top.id in (i.id1, i.id2))
O.run(500, True)

lp = params.load_liquid()
law = lp.power_law["PH101_e15"]
forces = [float(np.linalg.norm(O.forces.f(b.id))) for b in spheres]
summary = {
    "yade_version": yade.config.version,
    "numpy": np.__version__,
    "spheres": len(spheres),
    "interactions": sum(1 for i in O.interactions if i.isReal),
    "contacts_of_swollen_sphere_after_growth": grown_contacts,
    "iterations": O.iter,
    "dt_s": O.dt,
    "max_force_N": max(forces),
    "all_finite": bool(
        all(math.isfinite(v) for v in forces) and all(math.isfinite(c) for b in spheres for c in b.state.pos)
    ),
    "swollen_radius_m": top.shape.radius,
    "growth_factor": f,
    "mass_ratio": top.state.mass / m_before,
    "inertia_ratio": top.state.inertia[0] / i_before,
    "front_at_1s_m": float(liquid.PowerLaw(law.a, law.b).depth(1.0)),
    "material_density_kg_m3": spheres[0].material.density,
}
write_json(out, summary)
print("check_install:", summary)
