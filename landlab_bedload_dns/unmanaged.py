"""Borrowed array views for the kernels (numba).

Numba counts references to every array it passes between compiled functions:
each call of a helper that takes arrays increments and decrements the counter
of each, with atomic instructions.  The per-grain helpers of the integrator are
called millions of times a second with a dozen arrays each, so the counting
costs a large share of a step.  :func:`borrowed` returns a view of an array
that shares its data but not its counter (numba skips the counting of such an
array).  The view owns nothing: it is valid only while the array it was taken
from is alive, so take it only of arrays that outlive every use of the view —
arrays given by the Python caller of a kernel, or arrays the kernel holds on
to (:func:`hold`) until it is done.

A borrowed view still costs a call of the counting functions (which return at
once for it).  :data:`njit_uncounted` compiles a function without the counting
altogether: it may take, index and slice arrays, but not create them (numba
refuses to compile one that does).  The integrator's per-grain helpers that
allocate nothing are compiled so; numba hands the setting down to the
functions they call that do not set it themselves.
"""

from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


njit_uncounted = njit(cache=True, _nrt=False)
"""Decorator: ``njit(cache=True)`` without reference counting (see the module's text).

Examples
--------
>>> import numpy as np
>>> @njit_uncounted
... def row_sum(a, i):
...     return a[i].sum()
>>> float(row_sum(np.arange(6.0).reshape(2, 3), 1))
12.0
"""


njit_counted = njit(cache=True, _nrt=True)
"""Decorator: ``njit(cache=True)`` with reference counting even when called from an uncounted function.

For the helpers that create arrays: without it they would inherit the
setting of an :data:`njit_uncounted` caller and fail to compile.
"""


@intrinsic
def borrowed(typingctx, arr):
    """A view of ``arr`` (same data, shape, strides) without a reference count.

    Examples
    --------
    >>> import numpy as np
    >>> from numba import njit
    >>> @njit
    ... def total(a):
    ...     b = borrowed(a)
    ...     b[0] = 5.0
    ...     return b.sum()
    >>> a = np.ones(3)
    >>> float(total(a)), float(a[0])
    (7.0, 5.0)
    """
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, args[0])
        view = context.make_array(sig.return_type)(context, builder)
        for name in ("nitems", "itemsize", "data", "shape", "strides"):
            setattr(view, name, getattr(src, name))
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return arr(arr), codegen


@njit(cache=True)
def hold(arrays):
    """Use ``arrays`` (a tuple) here, so that they stay alive up to this point of the caller."""
    return len(arrays)
