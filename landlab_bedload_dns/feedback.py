"""The momentum the flow loses to the moving grains (``fluid_feedback``, an option).

The drag the flow exerts on a moving grain is momentum the flow loses.  In a
flow that is uniform along the bed, the fluid shear stress at height ``z`` is
the bed shear stress ``tau = rho u*^2`` less the drag per bed area of the
moving grains above ``z``, and a mixing length ``kappa (z - z_d)`` turns that
local stress into the velocity gradient

    dU/dz = sqrt(tau_f(z) / rho) / (kappa (z - z_d)),

which is the log law ``U0`` where ``tau_f = tau`` (Bagnold 1956 and Owen 1964
for the stress the moving layer takes; YADE's HydroForceEngine solves the same
balance in its coupled mode).  Only grains whose centres stand above the
mean crest count: below it the drag is the bed's roughness, which the log
law's datum and ``z0`` already stand for.  So does the drag of grains slower
than ``feedback_min_speed u*`` (``PhysicsOptions``): they stand, as far as the
flow can tell, where a resting grain would.  The drag is kept in :data:`FB_BINS` bins of
height ``dz`` above the datum (the last bin takes every grain above it); the
kernel relaxes them toward the drag of each step and sets them against the
stress the flow brings at that time, ``tau (1 + A f)**2``.  Each grain's flow is then
scaled by ``U / U0`` at its centre (:func:`velocity_ratio`), on top of the
turbulent factor.

Examples
--------
All the drag of the moving grains taken in one bin, a quarter of ``tau``:
below the bin the fluid keeps ``sqrt(3/4)`` of its stress velocity, so the
velocity is that share of the log law's; above, the deficit stays what it was
at the bin.

>>> import numpy as np
>>> drag = np.zeros(FB_BINS)
>>> drag[20] = 0.25                       # Pa, of tau = 1 Pa
>>> phi, deficit = np.empty(FB_BINS), np.empty(FB_BINS + 1)
>>> stress_profile(drag, 1.0, 1e-3, 1e-4, phi, deficit)
>>> r = velocity_ratio(0.01, phi, deficit, 1e-3, 1e-4)      # 10 bins up: below the bin
>>> bool(abs(r - np.sqrt(0.75)) < 1e-12)
True
"""

import math

from numba import njit

#: Bins of the moving grains' drag above the datum.
FB_BINS = 240
#: Bins per D50: the bins span ``FB_BINS / FB_PER_D50`` = 24 D50 above the datum.
FB_PER_D50 = 10.0


@njit(cache=True)
def bin_of(s, dz):
    """Bin of height ``s`` (m) above the datum: below the datum the first, above the last bin the last."""
    if s <= 0.0:
        return 0
    return min(int(s / dz), FB_BINS - 1)


@njit(cache=True)
def _edge(b, dz, z0):
    """Height of the lower edge of bin ``b`` above the datum, not below ``z0`` (where the log law starts)."""
    return max(b * dz, z0)


@njit(cache=True)
def stress_profile(drag, tau, dz, z0, phi, deficit):
    """Fill ``phi`` and ``deficit`` from the drag per bed area ``drag`` (Pa) in each bin.

    ``phi[b]``: the fluid's stress velocity at the middle of bin ``b`` over
    ``u*``, ``sqrt(max(1 - D(b) / tau, 0))`` with ``D(b)`` the drag above that
    height (half of bin ``b``'s own).  ``deficit[b]``: what the velocity at
    the lower edge of bin ``b`` lacks of the log law's, in ``u* / kappa``,
    ``sum over the bins below of (1 - phi) ln(top / bottom)``.  Without drag
    ``phi`` is 1 and ``deficit`` 0, exactly.
    """
    above = 0.0
    for b in range(FB_BINS - 1, -1, -1):
        taken = above + 0.5 * drag[b]
        phi[b] = math.sqrt(max(1.0 - taken / tau, 0.0)) if taken != 0.0 else 1.0
        above += drag[b]
    deficit[0] = 0.0
    for b in range(FB_BINS):
        lo = _edge(b, dz, z0)
        hi = _edge(b + 1, dz, z0)
        d = (1.0 - phi[b]) * math.log(hi / lo) if hi > lo and phi[b] != 1.0 else 0.0
        deficit[b + 1] = deficit[b] + d


@njit(cache=True)
def velocity_ratio(s, phi, deficit, dz, z0):
    """``U / U0`` at height ``s`` (m) above the datum (:func:`stress_profile`'s ``phi`` and ``deficit``).

    Below ``z0``, where the log law is zero, the ratio just above it; above
    the last bin the deficit stays that of its top.  1 exactly without drag.
    """
    log_u0, b, log_in_bin = ratio_terms(s, dz, z0)
    return ratio_from_terms(log_u0, b, log_in_bin, phi, deficit)


@njit(cache=True)
def ratio_terms(s, dz, z0):
    """What :func:`velocity_ratio` at height ``s`` takes from the height alone: ``(ln(s / z0), bin, ln(s / edge))``.

    The bin is ``FB_BINS`` above the last bin; ``s`` is taken at least ``e z0``.
    A resting grain keeps them from step to step (:func:`.forcing.update_factors`).
    """
    s_eval = max(s, math.e * z0)          # the grain's centre may sit below the flow its top meets
    log_u0 = math.log(s_eval / z0)
    if s_eval >= FB_BINS * dz:
        return log_u0, FB_BINS, 0.0
    b = int(s_eval / dz)
    return log_u0, b, math.log(s_eval / _edge(b, dz, z0))


@njit(cache=True)
def ratio_from_terms(log_u0, b, log_in_bin, phi, deficit):
    """:func:`velocity_ratio` from its :func:`ratio_terms` and the profile of this step."""
    if b == FB_BINS:
        return 1.0 - deficit[FB_BINS] / log_u0
    d = deficit[b] + ((1.0 - phi[b]) * log_in_bin if phi[b] != 1.0 else 0.0)
    return 1.0 - d / log_u0


@njit(cache=True)
def relax(drag, step_drag, weight):
    """Move the kept drag toward this step's, ``drag += weight (step_drag - drag)``, and clear ``step_drag``."""
    for b in range(FB_BINS):
        drag[b] += weight * (step_drag[b] - drag[b])
        step_drag[b] = 0.0
