import numpy as np, time, collections
from tests.test_integrator import cloud_over_bed
from landlab_bedload_dns import Patch
bed, nb = cloud_over_bed(2000, seed=2)
p = Patch(bed, dt=1e-3)
p.run(duration=0.3)
r = p.run(duration=0.01)
st = p.bed.state[nb:]
print(np.bincount(st, minlength=5))
print(r.diagnostics["transitions"])
ev = r.events
c = collections.Counter((int(a),int(b)) for a,b in ev[:,2:4]); print(c.most_common(10))
g = collections.Counter(ev[:,1].astype(int)); print(g.most_common(5))
i = g.most_common(1)[0][0]
np.set_printoptions(precision=7, suppress=True, linewidth=200)
print(ev[ev[:,1]==i][:20])
for j in set(ev[ev[:,1]==i][:,7].astype(int)):
    if j>=0: print(j, p.bed.state[j], p.bed.contacts[j], p.bed.velocities[j])
print("grain", p.bed.state[i], p.bed.contacts[i], p.bed.velocities[i])
