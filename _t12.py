import numpy as np, pickle, collections, copy
p = pickle.load(open("/tmp/p3.pkl","rb"))
q = copy.deepcopy(p)
r = q.run(duration=0.002)
g = collections.Counter(r.events[:,1].astype(int)); print(g.most_common(3), r.diagnostics["event_bisections"])
G = g.most_common(1)[0][0]
b = p.bed
print("start", b.state[G], b.contacts[G], b.positions[G], b.velocities[G])
import sys; sys.stdout.flush()
import os
os.environ["G"] = str(G)
