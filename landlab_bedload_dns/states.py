"""Grain states of the contact-constrained integrator (PHYSICS.md §2).

The codes are small integers so that numba kernels and ``int8`` arrays can
hold them.  ``STATE_NAMES`` maps each code to its name.

Examples
--------
>>> from landlab_bedload_dns.states import REST, STATE_NAMES
>>> STATE_NAMES[REST]
'REST'
"""

FIXED = 0  #: bottom-layer grain that never moves
REST = 1  #: static on three or more supports
ROLL1 = 2  #: moving in contact with one grain
ROLL2 = 3  #: moving in the groove of two grains
FREE = 4  #: moving without contact

STATE_NAMES = {FIXED: "FIXED", REST: "REST", ROLL1: "ROLL1", ROLL2: "ROLL2", FREE: "FREE"}

#: Most supports stored per grain (columns of ``GrainBed.supports``).
MAX_SUPPORTS = 12
