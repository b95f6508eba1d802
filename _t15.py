import numpy as np, collections, pickle, sys
from tests.test_integrator import *
bed, n_bed = cloud_over_bed(200, seed=2)
p = Patch(bed, dt=1e-3); p.run(duration=0.2)
pickle.dump(p, open("/tmp/p4.pkl","wb"))
r = p.run(duration=0.002)
ev = r.events
g = collections.Counter(ev[:,1].astype(int)); print(g.most_common(4), r.diagnostics["event_bisections"], r.diagnostics["stalled_substeps"])
c = collections.Counter((int(a),int(b)) for a,b in ev[:,2:4]); print(c.most_common(6))
G = g.most_common(1)[0][0]
np.set_printoptions(precision=8, suppress=True, linewidth=200)
e = ev[ev[:,1]==G]; print(e[:12])
print(r.diagnostics)
