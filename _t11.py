import numpy as np, pickle, sys
if sys.argv[1] == "save":
    from tests.test_integrator import cloud_over_bed
    from landlab_bedload_dns import Patch
    bed, nb = cloud_over_bed(2000, seed=2)
    p = Patch(bed, dt=1e-3); p.run(duration=0.3)
    pickle.dump(p, open("/tmp/p3.pkl","wb"))
else:
    import landlab_bedload_dns.integrator as K
    G = 1818
    o = K.choose_moving_motion
    def w(i, x, v, ids, k, *a):
        r = o(i, x, v, ids, k, *a)
        if i == G: print("choose", np.array(x), np.array(v), ids[:k], "->", r, a[5][i]); 
        return r
    K.choose_moving_motion = w
    o2 = K.find_event
    def w2(i, st, x, v, ca, cb, *a):
        r = o2(i, st, x, v, ca, cb, *a)
        if i == G and r[0]: print("  event", st, ca, cb, r, np.array(x))
        return r
    K.find_event = w2
    p = pickle.load(open("/tmp/p3.pkl","rb"))
    b = p.bed
    print("start", b.state[G], b.contacts[G], b.positions[G], b.velocities[G])
    import itertools
    p.run(duration=0.001)
