import numpy as np
import landlab_bedload_dns.integrator as K
orig = K.choose_moving_motion
def wrapped(i, x, v, ids, k, *a):
    r = orig(i, x, v, ids, k, *a)
    print("choose", i, np.array(x), np.array(v), ids[:k], k, "->", r)
    return r
K.choose_moving_motion = wrapped
o2 = K.stationary_touching
def w2(*a):
    r = o2(*a); print("touching", r, a[9][:r]); return r
K.stationary_touching = w2
o3 = K.restitution
def w3(st, par):
    r=o3(st,par); print("St", st, "e", r); return r
K.restitution=w3
from landlab_bedload_dns import GrainBed, Patch
s = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.5, np.sqrt(0.75), 0.5]]) * 0.001
top = s.mean(axis=0) + [0.0, 0.0, 0.003]
bed = GrainBed.from_arrays(np.vstack([s, top]), np.full(4, 0.001), [1, 1, 1, 0], 0.006, 0.006)
res = Patch(bed).run(duration=0.035)
