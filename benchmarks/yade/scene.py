"""YADE side of benchmarks/yade_compare.py: the same bed under the same log-law profile (run with ``yade -n -x``).

Arguments: ``bed.npz shields spinup window out.json``.  The bed file holds the grain centres,
diameters, fixed flags, the box and the log-law datum and roughness length of the package's patch.
HydroForceEngine (Maurin et al. 2015) applies Dallavalle drag at each grain's centre from the
prescribed profile, and buoyancy (steady flow: wall-normal only); no turbulence, no lift, no
hindrance (solid fraction profile left at zero).  Contacts: ViscElMat, normal restitution 0.5 (the
wet restitution the package's Stokes-number rule gives at St ~ 300), tangential friction tan = 0.5,
contact time 5e-4 s, time step contact time / 20.
"""

import json
import math
import sys
import time

import numpy as np

bed_path, shields, spinup, window, out_path = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), \
    float(sys.argv[4]), sys.argv[5]
bed = np.load(bed_path)
pos, diam, fixed = bed["positions"], bed["diameters"], bed["fixed"].astype(bool)
length, width = float(bed["length"]), float(bed["width"])
z_d, z0, d50 = float(bed["datum"]), float(bed["z0"]), float(bed["d50"])
rho, rho_s, g, nu, kappa = 1000.0, 2650.0, 9.81, 1.0e-6, 0.41
u_star = math.sqrt(shields * (rho_s / rho - 1.0) * g * d50)
tc, en = 5.0e-4, 0.5

O.periodic = True
height = pos[:, 2].max() + 30 * d50
O.cell.setBox(length, width, height)
mat = O.materials.append(ViscElMat(en=en, et=1.0, tc=tc, frictionAngle=math.atan(0.5), density=rho_s))
ids = []
for p, d, f in zip(pos, diam, fixed):
    b = sphere(tuple(p), 0.5 * d, material=mat)
    if f:
        b.dynamic = False
    i = O.bodies.append(b)
    if not f:
        ids.append(i)

dz = d50 / 20.0
n_cell = int(math.ceil(height / dz))
z_mid = (np.arange(n_cell + 1) + 0.5) * dz
profile = np.where(z_mid - z_d > z0, u_star / kappa * np.log(np.maximum(z_mid - z_d, z0) / z0), 0.0)
hydro = HydroForceEngine(densFluid=rho, viscoDyn=nu * rho, zRef=0.0, gravity=Vector3(0, 0, -g), deltaZ=dz,
                         expoRZ=0.0, lift=False, nCell=n_cell, vCell=length * width * dz, ids=ids,
                         phiPart=[0.0] * (n_cell + 1), vxFluid=list(profile), steadyFlow=True, label="hydro")
hydro.vFluctX = [0.0] * len(O.bodies)       # read per body even without turbulent fluctuations
hydro.vFluctY = [0.0] * len(O.bodies)
hydro.vFluctZ = [0.0] * len(O.bodies)
volumes = np.pi / 6.0 * diam[~fixed] ** 3
samples = []


def measure():
    if O.time >= spinup:
        vx = np.array([O.bodies[i].state.vel[0] for i in ids])
        samples.append(float(np.sum(volumes * vx) / (length * width)))


O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb()], allowBiggerThanPeriod=True),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_ViscElMat_ViscElMat_ViscElPhys()],
                    [Law2_ScGeom_ViscElPhys_Basic()]),
    hydro,
    PyRunner(command="measure()", virtPeriod=1.0e-3),
    NewtonIntegrator(gravity=Vector3(0, 0, -g), damping=0.0),
]
O.dt = tc / 20.0
t0 = time.perf_counter()
O.run(int(round((spinup + window) / O.dt)), True)
wall = time.perf_counter() - t0
q = float(np.mean(samples)) if samples else float("nan")
with open(out_path, "w") as f:
    json.dump({"shields": shields, "q": q, "q_star": q / math.sqrt((rho_s / rho - 1.0) * g * d50**3),
               "wall_s": wall, "simulated_s": spinup + window, "dt": O.dt, "steps": O.iter, "grains": len(O.bodies),
               "samples": len(samples), "q_series": samples}, f)
