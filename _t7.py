import numpy as np, pickle, collections
import landlab_bedload_dns.integrator as K
cnt = collections.Counter()
o2 = K.find_event
def w(i, st, x, v, ca, cb, cand, ncand, pos, gconst, par, L, W):
    r = o2(i, st, x, v, ca, cb, cand, ncand, pos, gconst, par, L, W)
    if r[0]: cnt[(i, st, r[0], r[1], ca, cb)] += 1
    return r
K.find_event = w
p = pickle.load(open("/tmp/p.pkl","rb"))
p.run(duration=0.001)
for k, v in cnt.most_common(8): print(k, v, p.bed.state[k[3]] if k[3]>=0 and k[2]==1 else "")
