import numpy as np, pickle, sys, os
if sys.argv[1] == "save":
    from tests.test_integrator import *
    bed, nb = cloud_over_bed(40, seed=1)
    p = Patch(bed, dt=5e-4)
    p.run(duration=0.16)
    pickle.dump(p, open("/tmp/p.pkl","wb"))
else:
    import landlab_bedload_dns.integrator as K
    o = K.choose_moving_motion
    def w(i, x, v, ids, k, *a):
        r = o(i, x, v, ids, k, *a)
        if i == 1787: print("choose", np.array(v), ids[:k], "->", r, a[5][i])
        return r
    K.choose_moving_motion = w
    o2 = K.find_event
    p = pickle.load(open("/tmp/p.pkl","rb"))
    p.run(duration=0.0005)
