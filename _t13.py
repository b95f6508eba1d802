import numpy as np
from tests.test_integrator import cloud_over_bed
from landlab_bedload_dns import Patch
bed, nb = cloud_over_bed(2000, seed=2)
p = Patch(bed, dt=1e-3); r = p.run(duration=0.5)
b = p.bed
st = b.state[nb:]; print(np.bincount(st, minlength=5))
sp = np.linalg.norm(b.velocities[nb:],axis=1)
for s in (2,3,4): print(s, np.percentile(sp[st==s],[10,50,90]) if (st==s).any() else None)
z = b.positions[nb:,2]; print("z pct", np.percentile(z,[10,50,90]), "bed top", (bed.positions[:nb,2]+bed.radii[:nb]).max())
# contacts partner states for ROLL1
c = b.contacts[nb:][st==2,0]; print("ROLL1 partner states", np.bincount(b.state[c], minlength=5))
