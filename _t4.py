import numpy as np, time, sys
from tests.test_integrator import *
bed, nb = cloud_over_bed(40, seed=1)
p = Patch(bed, dt=5e-4)
t=time.time()
for k in range(30):
    r = p.run(duration=0.01)
    print(k, round(time.time()-t,2), r.diagnostics["grain_substeps"], r.diagnostics["substeps"], r.diagnostics["event_bisections"], r.diagnostics["stalled_substeps"], p._nmov[0], flush=True)
