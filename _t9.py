import numpy as np, time
from tests.test_integrator import cloud_over_bed
from landlab_bedload_dns import Patch
bed, nb = cloud_over_bed(2000, seed=2)
p = Patch(bed, dt=1e-3)
p.run(duration=0.001)
for k in range(16):
    t=time.time(); r = p.run(duration=0.05); el=time.time()-t
    d=r.diagnostics
    print(k, round(el,2), d["grain_substeps"], round(el/d["grain_substeps"]*1e6,2), "us/gs", d["event_bisections"], d["stalled_substeps"], p._nmov[0], d["stick_moving"], d["rebound_moving"], flush=True)
