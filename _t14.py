import time, numpy as np
from tests.test_integrator import *
bed, n_bed = cloud_over_bed(40, seed=1)
for chunk in range(6):
    pass
p = Patch(bed, dt=5e-4)
t=time.time()
for k in range(6):
    r = p.run(duration=0.05); print(k, round(time.time()-t,2), r.diagnostics["event_bisections"], r.diagnostics["stalled_substeps"], flush=True)
bed, n_bed = cloud_over_bed(200, seed=2)
p = Patch(bed, dt=1e-3); t=time.time()
for k in range(8):
    r = p.run(duration=0.05); print("c", k, round(time.time()-t,2), r.diagnostics["event_bisections"], r.diagnostics["stalled_substeps"], p._nmov[0], flush=True)
