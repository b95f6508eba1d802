import numpy as np
from tests.test_integrator import *
bed, nb = cloud_over_bed(40, seed=1)
p = Patch(bed, dt=5e-4)
p.run(duration=0.16)
r = p.run(duration=0.01)
ev = r.events
g, c = np.unique(ev[:,1], return_counts=True)
i = int(g[np.argmax(c)]); print("grain", i, c.max(), r.diagnostics)
np.set_printoptions(linewidth=220, precision=7, suppress=True)
e = ev[ev[:,1]==i]
print(e[:30])
print(p.bed.state[i], p.bed.contacts[i], p.bed.velocities[i])
b = p.bed
x = b.positions[i]
for j in (1717,1505,1554):
    d = x - b.positions[j]; d[:2] -= np.array([b.length,b.width])*np.round(d[:2]/[b.length,b.width])
    print(j, b.state[j], np.linalg.norm(d)-b.radii[i]-b.radii[j], d/np.linalg.norm(d))
from landlab_bedload_dns.contacts import rest_test
ns = []
for j in (1717,1505,1554):
    d = x - b.positions[j]; d[:2] -= np.array([b.length,b.width])*np.round(d[:2]/[b.length,b.width]); ns.append(d/np.linalg.norm(d))
ns=np.array(ns); print("det", np.linalg.det(ns)); f=np.empty(3); print(rest_test(ns,3,(0.,0.,-1.),f), f)
