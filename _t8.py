import numpy as np, pickle
p = pickle.load(open("/tmp/p.pkl","rb"))
b = p.bed
np.set_printoptions(precision=6, suppress=True, linewidth=200)
for i in (1800, 1808, 1725):
    print(i, b.state[i], b.positions[i], b.velocities[i], b.radii[i], b.contacts[i], b.supports[i][:4])
def rel(i,j):
    d = b.positions[i]-b.positions[j]; d[:2]-=np.array([b.length,b.width])*np.round(d[:2]/[b.length,b.width]); 
    return np.linalg.norm(d)-b.radii[i]-b.radii[j], d/np.linalg.norm(d)
print(rel(1808,1725), rel(1800,1808))
