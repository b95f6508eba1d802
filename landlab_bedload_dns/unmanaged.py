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
"""

from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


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
