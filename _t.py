import numpy as np
from landlab_bedload_dns import GrainBed, Patch
s = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.5, np.sqrt(0.75), 0.5]]) * 0.001
top = s.mean(axis=0) + [0.0, 0.0, 0.003]
bed = GrainBed.from_arrays(np.vstack([s, top]), np.full(4, 0.001), [1, 1, 1, 0], 0.006, 0.006)
p = Patch(bed)
res = p.run(duration=0.2)
np.set_printoptions(linewidth=200, precision=6)
print(res.events)
print(res.bed.positions[3], res.bed.velocities[3], res.bed.contacts[3])
d = res.bed.positions[3]-res.bed.positions[:3]; print(np.linalg.norm(d,axis=1)-0.001)
