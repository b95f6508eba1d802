"""Where a patch run's time goes: the kernel's phases timed by the CPU's cycle counter (opt-in).

``Patch.run(..., profile=True)`` asks the kernels to mark the start of each
phase of a step (:func:`lap`): the cycles since the last mark are charged to
the phase then running.  The marks go into a small int64 array of the run,
the clock (``CLOCK_SLOTS`` long), and cost nothing but a test when profiling
is off; on, each reads the counter (about 12 ns here, against 0.4 µs for the
cheapest grain-sub-step and several µs for one with events; a step makes
about 20 marks and a grain-sub-step 2-7), so a profiled run is under 1 %
slower and gives the same result to the last bit.
The cycles are turned into seconds with the rate of the counter over the
kernel calls of the run (:func:`seconds`).

Forces are not a phase: they are worked out inside most phases (a trial
step, an event search, a REST test), too often and too briefly to mark each.

Examples
--------
>>> import numpy as np
>>> clock = np.zeros(CLOCK_SLOTS, dtype=np.int64)
>>> start(clock)
>>> lap(clock, PH_SERIES)          # the series phase starts
>>> lap(clock, PH_SETTLING)        # and ends: its cycles are charged to it
>>> stop(clock)                    # the settling phase ends; off
>>> before = clock.copy()
>>> lap(clock, PH_SERIES)          # off: nothing happens
>>> bool((clock == before).all()), bool(clock[_COST + PH_SERIES] > 0), bool(clock[_COST + PH_TURBULENCE] == 0)
(True, True, True)
"""

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .unmanaged import njit_uncounted

#: The phases, in the order a step runs them: names for :func:`seconds`.
PHASES = ("turbulence", "sheltering", "rest_tests", "substep_count", "isolated_grains", "neighbour_lists",
          "two_rates", "moving_contacts", "path_setup", "integration", "neighbour_queries", "event_search",
          "event_location", "event_resolution", "standing_still", "overlap_undo", "settling", "series")
(PH_TURBULENCE, PH_SHELTERING, PH_REST_TESTS, PH_SUBSTEP_COUNT, PH_ISOLATED, PH_LISTS, PH_TWO_RATES,
 PH_MOVING_CONTACTS, PH_PATH_SETUP, PH_INTEGRATION, PH_NEIGHBOURS, PH_EVENT_SEARCH, PH_EVENT_LOCATION,
 PH_EVENT_RESOLUTION, PH_STANDING, PH_OVERLAP_UNDO, PH_SETTLING, PH_SERIES) = range(len(PHASES))
N_PHASES = len(PHASES)

# the clock: on/off, the last mark and the phase running, then the cycles of each phase
_ON, _STAMP, _PHASE, _COST = 0, 1, 2, 3
#: Length of the clock (int64 slots).
CLOCK_SLOTS = _COST + N_PHASES


@intrinsic
def cycles(typingctx):
    """The CPU's cycle counter (``llvm.readcyclecounter``: ``rdtsc`` on x86), an int64."""
    def codegen(context, builder, sig, args):
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.IntType(64), []),
                                            "llvm.readcyclecounter")
        return builder.call(fn, [])
    return types.int64(), codegen


@njit_uncounted
def lap(clock, phase):
    """Charge the cycles since the last mark to the phase running, and start ``phase`` (profiling on)."""
    if clock[_ON] == 0:
        return
    now = cycles()
    if clock[_PHASE] >= 0:
        clock[_COST + clock[_PHASE]] += now - clock[_STAMP]
    clock[_STAMP] = now
    clock[_PHASE] = phase


@njit(cache=True)
def start(clock):
    """Switch profiling on; no phase runs until the first :func:`lap`."""
    clock[_ON] = 1
    clock[_PHASE] = -1


@njit(cache=True)
def stop(clock):
    """Charge the phase running and switch profiling off (it stays off until :func:`start`)."""
    lap(clock, -1)
    clock[_ON] = 0


@njit(cache=True)
def now():
    """The cycle counter read from Python (to find its rate)."""
    return cycles()


def seconds(clock, cycles_per_second):
    """Seconds spent in each phase: ``{name: s}`` (in the order of :data:`PHASES`)."""
    return {name: clock[_COST + k] / cycles_per_second for k, name in enumerate(PHASES)}
