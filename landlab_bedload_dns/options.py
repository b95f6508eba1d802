"""Physics options of a patch: named, validated, with the defaults of PHYSICS.md.

:class:`PhysicsOptions` is the single truth about them: ``Patch(**options)``
passes its keywords here, the numba kernels read the packed array of
:meth:`PhysicsOptions.to_array`, and output files store :meth:`as_dict`.

Examples
--------
>>> opts = PhysicsOptions(mode="slide", added_mass_coefficient=0.0)
>>> opts.mode, opts.critical_stokes
('slide', 105.0)
>>> PhysicsOptions(mode="spin")
Traceback (most recent call last):
...
ValueError: mode must be one of ['roll', 'slide'], got 'spin'
"""

import dataclasses
import math

import numpy as np

from ._validation import finite, non_negative, one_of, positive
from .flow import DATUM_OFFSET, KS_OVER_D50
from .forces import DRAG_LAWS

RESTITUTION_MODELS = {"stokes": 0, "constant": 1}
DRAG_EVALUATIONS = {"profile": 0, "centre": 1}
MODES = {"roll": 0, "slide": 1}
MOVING_CONTACTS = {"wait": 0, "paths": 1}
RATES_SHARED, RATES_TWO, RATES_MULTI = 0, 1, 2
SUBSTEP_RATES = {"shared": RATES_SHARED, "two_rate": RATES_TWO, "multi_rate": RATES_MULTI}

# indices into the packed parameter array read by the kernels
(P_RHO_S, P_RHO, P_NU, P_GX, P_GY, P_GZ, P_CM, P_MODE, P_DRAG_ON, P_DRAG_LAW, P_CD, P_REST_MODEL,
 P_E_DRY, P_E_CONST, P_ST_C, P_SUBSTEP, P_UX, P_MAX_SUBSTEPS, P_CENTRE, P_CL, P_SHELTER, P_S0, P_ETA_S,
 P_DECAY, P_REACH, P_INV_UC) = range(26)
# the flow's state, written by the Patch: kind, u*, datum, z0, amplitude, turbulence grid
(P_FLOW_KIND, P_USTAR, P_ZD, P_Z0, P_AMP, P_FL_T0, P_FL_DT) = range(26, 33)
P_FLUID_ACC = 33
# benchmark switch set by Patch.set_skips, not a physics option: re-test every REST grain every step
P_RETEST_ALL = 34
# grid index of the first value the Patch keeps of its turbulence record (it drops what is behind)
P_FL_ORIGIN = 35
P_PATHS = 36
# the kernel's force-cache epoch: positive while run_steps runs, negative (cache off) outside it
P_FC_EPOCH = 37
P_MU_IMPACT = 38
P_RATES = 39
# benchmark switch set by Patch.set_skips: the moving grains' neighbour lists (1) or cell queries only (0)
P_NEIGHBOUR_LISTS = 40
# benchmark switch set by Patch.set_skips: isolated free grains take a step's sub-steps in one go (1) or not (0)
P_ISOLATED = 41
# the fluid's loss to the moving grains (fluid_feedback): on, relaxation time (s; the Patch sets it
# from D50 / u*), height of the drag bins above the datum (m; the Patch sets it from D50)
P_FEEDBACK = 42
P_FB_TIME = 43
P_FB_DZ = 44
# (the Patch sets it from datum_offset D50) the mean crest's height above the datum: the drag below it is the
# bed's own roughness, which the log law already stands for
P_FB_FLOOR = 45
# track_spin: free grains keep the spin they leave their supports with
P_SPIN = 46
# fluid_feedback: the least speed, in u*, of a moving grain whose drag the flow loses
P_FB_MIN_SPEED = 47
N_PARAMS = 48


@dataclasses.dataclass(frozen=True)
class PhysicsOptions:
    """Physical constants and model choices (PHYSICS.md; SI units).

    Parameters
    ----------
    rho_s, rho : float
        Grain and fluid density (kg/m**3).
    nu : float
        Kinematic viscosity (m**2/s).
    g : float
        Gravity (m/s**2); 0 switches weight off (a test option).
    bed_slope_angle : float
        Bed slope angle beta (radians): gravity is ``g (sin b, 0, -cos b)``.
    mode : {"roll", "slide"}
        Rolling without slip (``I = 2/5 m r**2``) or frictionless sliding.
    added_mass_coefficient : float
        ``C_m``; every moving state has translational inertia ``m + C_m rho V``.
    drag : bool
        Fluid drag on or off (off: a test option).
    drag_law : {"dallavalle", "schiller_naumann", "constant"}
    drag_coefficient : float
        ``C_D`` of the constant law.
    drag_evaluation : {"profile", "centre"}
        Drag integrated over the exposed height (default) or from the velocity
        at the grain centre times the exposed area (YADE's HydroForceEngine).
    lift : bool
        Lift ``1/2 rho C_L A [(U_top - v_x)**2 - (U_bot - v_x)**2]``; off by default.
    lift_coefficient : float
        ``C_L`` (0.2, Wiberg & Smith 1985).
    fluid_acceleration : bool
        The force ``(1 + C_m) rho V dU/dt`` of the accelerating fluid (turbulent
        records only, at the grain centre); off by default.  With it on, every
        exposed resting grain is re-tested at every step.
    datum_offset : float
        Depth of the log-law datum below the mean crest, in D50 [calibrated].
    ks_over_d50 : float
        Roughness height ``ks`` in D50; ``z0 = ks / 30`` [calibrated: 1 since 2026-12-18, 2 before;
        docs/calibration.md].
    shelter : bool
        Sheltering by upstream protruding grains (§3.3).
    shelter_s0, shelter_eta, shelter_decay, shelter_reach : float
        ``s0``, ``eta_s``, ``lambda`` and ``L_s`` of §3.3 [calibrated].
    advection_velocity : float
        ``Uc`` (m/s) of frozen turbulence; ``inf`` (default) applies the record
        uniformly over the patch.
    flow_update_interval : float
        Time (s) between updates of the datum, the exposure and the sheltering
        of resting grains (moving grains update their sheltering every step),
        rounded to a whole number of steps, at least one
        (:attr:`.Patch.flow_update_steps`) [choice: 0.01 s, every 10 steps of
        the default 1 ms; tied to time since 2026-12-18, so that a change of
        step is not also a change of the refresh. On six beds at tau* = 0.1,
        5 and 20 ms and a refresh at every step move q* by less than the
        ensemble resolves (within 0.8 standard errors), and 5 ms costs
        1.3x the wall time: benchmarks/README.md, "Run time against error"].
    uniform_flow : float
        Streamwise velocity (m/s) of a uniform flow acting on every moving
        grain (issue 3's scene; 0: still water).
    fluid_feedback : bool
        The flow loses to the moving grains the momentum their drag takes
        (log-law flow only) [choice: on since 2026-12-18; PHYSICS.md §3 has
        no such loss, and without it the moving grains took up to 11 times
        the bed shear stress at tau* = 0.2-0.3, docs/validation.md §1f].
        The fluid shear stress at height ``z`` is the stress the flow brings,
        ``tau (1 + A f)**2``, less the drag per bed area of the moving grains
        above ``z`` whose centres stand above the mean crest (below it the
        drag is the bed's roughness, which the log law already stands for;
        in bins of D50 / 10 above the datum, relaxed over
        ``feedback_relaxation`` D50 / u*), and the
        velocity integrates the mixing-length gradient of that local stress,
        ``dU/dz = sqrt(tau_f(z) / rho) / (kappa (z - z_d))``; each grain's
        flow is scaled by ``U / U0`` at its centre (with the turbulent factor).
        Without moving grains the flow is the log law to the last bit.
    feedback_min_speed : float
        With ``fluid_feedback``: the least speed, in ``u*``, of a moving grain
        whose drag the flow loses [choice: 0.1, the speed below which a grain
        does not count as moving for the grain velocity of §5]. A slower grain
        stands, as far as the flow can tell, where a resting grain would; its
        drag is the bed's roughness, which the log law already stands for.
        On three reference beds at tau* = 0.1, such grains took 36 % of the
        drag the rule of 0 counted and carried 0.6 % of the flux
        (docs/validation.md §1f). 0: every moving grain above the mean crest
        (the rule before 2026-12-18).
    feedback_relaxation : float
        Relaxation time of the fluid's loss, in ``D50 / u*`` [choice: 1].
    restitution : {"stokes", "constant"}
        ``e = e_dry (1 - St_c / St)`` above ``St_c``, or ``restitution_constant``.
    restitution_dry, restitution_constant : float
    critical_stokes : float
        ``St_c``: no rebound at or below it.
    track_spin : bool or None
        Free grains keep the spin they leave their supports with, and a grain
        that gains supports rolls on with the angular momentum about its
        contact point (one support) or the line through its two contact
        points (a groove) kept: ``v' = (m v + (I / r) w x n) / (m + I / r**2)``
        (PHYSICS.md §4 leaves the spin of a free grain open).  Roll mode
        only; not with ``impact_friction``.  ``None`` (default since
        2026-12-18): on where it applies, in roll mode without impact
        friction (the options then hold True or False).  False: every free
        grain lands without spin, and entering a state of larger inertia
        keeps ``inertia * speed`` (the default before).
    impact_friction : float
        Coulomb coefficient ``mu`` of the tangential impulse at an impact (a
        rebound off a stationary grain, or any impact between moving grains):
        the impulse that stops the contact slipping (the grains' spins taken
        as free, ``I = 2/5 m r**2``), at most ``mu`` times the normal impulse.
        0 (default): the paper's frictionless rebound; 0.5: the friction of
        the YADE comparison (benchmarks/README.md) [option].
    substep_fraction : float
        ``c``: a grain moves at most ``c D_min`` per sub-step (0.05, PHYSICS.md
        §5).  0.2 costs 2.7-3.5x fewer grain-sub-steps on the reference bed but
        raises q* by 7-15 % at tau* = 0.1-0.3 (six beds, 1.4-1.7 standard
        errors; benchmarks/README.md, "Sub-step fraction").
    max_substeps : int
        A step that would need more sub-steps is refused with an error.
    moving_contacts : {"paths", "wait"}
        How moving grains meet each other within a sub-step, in which they are
        advanced one after another.  ``"paths"`` (default): each meets the
        others where their own paths put them at the same time; a partner
        already past the impact is put back to it, one yet to get there is
        taken there; one that has stopped for the rest of the sub-step is met
        as a stationary grain and carries those that run into it until the
        sub-step ends; a safety net puts a grain still overlapping another back
        to its sub-step start.  ``"wait"``: each meets the others where they
        stand (some at the sub-step's end, some at its start), and a grain that
        overlaps one it separates from waits for the rest of the sub-step:
        faster at high stage, but dense moving layers stall and q* saturates
        below the published relations from tau* = 0.2 (docs/validation.md).
    substep_rates : {"multi_rate", "two_rate", "shared"}
        ``"multi_rate"`` (default since 2026-12-18): each moving grain takes
        the fewest of ``n``, ``n/2``, ... 1 sub-steps (``n`` the count the
        fastest grain needs) that keeps it within ``c D_min`` a sub-step;
        grains that may meet within the step take the larger count of the
        two; each count is a round of the step, the grains of the other
        rounds standing (``moving_contacts="paths"`` only).  Over twelve
        beds at tau* = 0.06-0.3 q* is 0.98-1.07x that of two rates (within
        1.8 standard errors), halving the step moves it by 0.2 standard
        errors, and it takes 1.06-1.26x less wall time (docs/validation.md,
        "Rounds per group of grains").
        ``"two_rate"`` (the default from 2026-12-17): the grains that one
        sub-step of the whole step keeps within ``c D_min / 10`` (from their
        velocity and force at the step's start) and that no fast grain can
        reach within the step take that one sub-step, after the others'
        sub-steps; in those they stand where they are, exchange impulses
        when met and join the others from then on.  ``"shared"``: every
        moving grain takes the sub-steps the fastest one needs (the default
        before, and the reference two rates were checked against).  Two
        rates are 1.2-1.6x faster than one on the reference bed at tau* =
        0.1-0.2; q* 0.98-1.07x the shared rate's over six beds at tau* =
        0.06-0.3 (within 1.3 standard errors) (docs/validation.md, 1e).
    """

    rho_s: float = 2650.0
    rho: float = 1000.0
    nu: float = 1.0e-6
    g: float = 9.81
    bed_slope_angle: float = 0.0
    mode: str = "roll"
    added_mass_coefficient: float = 0.5
    drag: bool = True
    drag_law: str = "dallavalle"
    drag_coefficient: float = 0.76
    drag_evaluation: str = "profile"
    lift: bool = False
    lift_coefficient: float = 0.2
    fluid_acceleration: bool = False
    datum_offset: float = DATUM_OFFSET
    ks_over_d50: float = KS_OVER_D50
    shelter: bool = True
    shelter_s0: float = 0.0
    shelter_eta: float = 0.5
    shelter_decay: float = 2.0
    shelter_reach: float = 5.0
    advection_velocity: float = math.inf
    flow_update_interval: float = 0.01
    uniform_flow: float = 0.0
    fluid_feedback: bool = True
    feedback_min_speed: float = 0.1
    feedback_relaxation: float = 1.0
    restitution: str = "stokes"
    restitution_dry: float = 0.8
    restitution_constant: float = 0.5
    critical_stokes: float = 105.0
    track_spin: bool | None = None
    impact_friction: float = 0.0
    substep_fraction: float = 0.05
    max_substeps: int = 10000
    moving_contacts: str = "paths"
    substep_rates: str = "multi_rate"

    def __post_init__(self):
        positive("rho_s", self.rho_s)
        positive("rho", self.rho)
        if not self.rho_s > self.rho:
            raise ValueError(f"rho_s must exceed rho for grains that settle, got {self.rho_s!r}")
        positive("nu", self.nu)
        non_negative("g", self.g)
        beta = finite("bed_slope_angle", self.bed_slope_angle)
        if not -0.5 * math.pi < beta < 0.5 * math.pi:
            raise ValueError(f"bed_slope_angle must lie in (-pi/2, pi/2) radians, got {beta!r}")
        one_of("mode", self.mode, MODES)
        non_negative("added_mass_coefficient", self.added_mass_coefficient)
        for name in ("drag", "lift", "shelter", "fluid_acceleration", "fluid_feedback"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        one_of("drag_law", self.drag_law, DRAG_LAWS)
        positive("drag_coefficient", self.drag_coefficient)
        one_of("drag_evaluation", self.drag_evaluation, DRAG_EVALUATIONS)
        non_negative("lift_coefficient", self.lift_coefficient)
        finite("datum_offset", self.datum_offset)
        positive("ks_over_d50", self.ks_over_d50)
        s0 = non_negative("shelter_s0", self.shelter_s0)
        if s0 > 1.0:
            raise ValueError(f"shelter_s0 must lie in [0, 1], got {s0!r}")
        for name in ("shelter_eta", "shelter_decay", "shelter_reach"):
            positive(name, getattr(self, name))
        if not self.advection_velocity > 0.0:
            raise ValueError(f"advection_velocity must be positive (inf: no advection), got "
                             f"{self.advection_velocity!r}")
        positive("flow_update_interval", self.flow_update_interval)
        finite("uniform_flow", self.uniform_flow)
        positive("feedback_relaxation", self.feedback_relaxation)
        non_negative("feedback_min_speed", self.feedback_min_speed)
        one_of("restitution", self.restitution, RESTITUTION_MODELS)
        for name in ("restitution_dry", "restitution_constant"):
            e = non_negative(name, getattr(self, name))
            if e > 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {e!r}")
        non_negative("critical_stokes", self.critical_stokes)
        non_negative("impact_friction", self.impact_friction)
        if self.track_spin is None:
            # where it applies (a frozen dataclass: set through object)
            object.__setattr__(self, "track_spin", self.mode == "roll" and self.impact_friction == 0.0)
        elif not isinstance(self.track_spin, (bool, np.bool_)):
            raise ValueError(f"track_spin must be True, False or None, got {self.track_spin!r}")
        if self.track_spin and self.mode != "roll":
            raise ValueError(f"track_spin needs mode='roll' (a sliding grain has no spin to keep), got "
                             f"mode={self.mode!r}")
        if self.track_spin and self.impact_friction > 0.0:
            raise ValueError(f"track_spin does not take impact_friction (the friction impulse would change the spin): "
                             f"got impact_friction={self.impact_friction!r}")
        c = positive("substep_fraction", self.substep_fraction)
        if c > 0.5:
            raise ValueError(f"substep_fraction must be at most 0.5, got {c!r}")
        if int(self.max_substeps) != self.max_substeps or self.max_substeps < 1:
            raise ValueError(f"max_substeps must be a positive whole number, got {self.max_substeps!r}")
        one_of("moving_contacts", self.moving_contacts, MOVING_CONTACTS)
        one_of("substep_rates", self.substep_rates, SUBSTEP_RATES)

    @property
    def gravity(self):
        """Gravity vector (m/s**2)."""
        b = self.bed_slope_angle
        return (self.g * math.sin(b), 0.0, -self.g * math.cos(b))

    def shields_scale(self, d50):
        """``R g D50`` (m**2/s**2), ``R = rho_s / rho - 1``: ``tau* = u*^2 / shields_scale``.

        ``sqrt(shields_scale * D50**2)`` is the Einstein scale of a flux per unit width.
        """
        return (self.rho_s / self.rho - 1.0) * self.g * d50

    def as_dict(self):
        """Every option by name (for output files)."""
        return dataclasses.asdict(self)

    def to_array(self):
        """Options packed for the numba kernels (indices ``P_*``)."""
        a = np.zeros(N_PARAMS)
        a[P_RHO_S], a[P_RHO], a[P_NU] = self.rho_s, self.rho, self.nu
        a[P_GX], a[P_GY], a[P_GZ] = self.gravity
        a[P_CM] = self.added_mass_coefficient
        a[P_MODE] = MODES[self.mode]
        a[P_DRAG_ON] = 1.0 if self.drag else 0.0
        a[P_DRAG_LAW] = DRAG_LAWS[self.drag_law]
        a[P_CD] = self.drag_coefficient
        a[P_REST_MODEL] = RESTITUTION_MODELS[self.restitution]
        a[P_E_DRY], a[P_E_CONST] = self.restitution_dry, self.restitution_constant
        a[P_ST_C] = self.critical_stokes
        a[P_MU_IMPACT] = self.impact_friction
        a[P_SUBSTEP] = self.substep_fraction
        a[P_UX] = self.uniform_flow
        a[P_MAX_SUBSTEPS] = self.max_substeps
        a[P_CENTRE] = DRAG_EVALUATIONS[self.drag_evaluation]
        a[P_CL] = self.lift_coefficient if self.lift else 0.0
        a[P_SHELTER] = 1.0 if self.shelter else 0.0
        a[P_S0], a[P_ETA_S] = self.shelter_s0, self.shelter_eta
        a[P_DECAY], a[P_REACH] = self.shelter_decay, self.shelter_reach
        a[P_INV_UC] = 1.0 / self.advection_velocity
        a[P_FL_DT] = 1.0
        a[P_FLUID_ACC] = 1.0 if self.fluid_acceleration else 0.0
        a[P_PATHS] = MOVING_CONTACTS[self.moving_contacts]
        a[P_RATES] = SUBSTEP_RATES[self.substep_rates]
        a[P_NEIGHBOUR_LISTS] = 1.0
        a[P_ISOLATED] = 1.0
        a[P_FEEDBACK] = 1.0 if self.fluid_feedback else 0.0
        a[P_SPIN] = 1.0 if self.track_spin else 0.0
        a[P_FB_MIN_SPEED] = self.feedback_min_speed
        return a
