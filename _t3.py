import numpy as np
from tests.test_integrator import *
for mode in ("slide","roll"):
    res = Patch(on_top_of_sphere(1e-4), drag=False, added_mass_coefficient=0.0, mode=mode, dt=1e-3).run(duration=0.5)
    print(mode, leaving_angle(res), 2/3, 10/17, res.diagnostics["event_bisections"])
for dt in (2e-3, 1e-3, 5e-4, 2.5e-4):
    print(dt, groove_error(dt)/0.005)
