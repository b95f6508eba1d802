"""Vectors between Landlab links and nodes: slopes at nodes, fluxes on links.

Link data in Landlab are components along each link (tail to head).  The
gradient vector at a node is the least-squares fit to the components on its
active links, which is exact for a planar surface on raster and hex grids
alike and needs no links through closed boundaries.  A node vector field goes
back onto links as the mean of the two end vectors projected on the link,
with a non-core end taking the core end's vector (no jump in flux where the
patches stop), and zero on inactive links (closed boundaries pass nothing).

Examples
--------
>>> import numpy as np
>>> from landlab import RasterModelGrid
>>> grid = RasterModelGrid((4, 5), xy_spacing=2.0)
>>> z = 0.1 * grid.x_of_node + 0.05 * grid.y_of_node
>>> gx, gy = node_gradient_vectors(grid, grid.calc_grad_at_link(z))
>>> np.allclose(gx[grid.core_nodes], 0.1), np.allclose(gy[grid.core_nodes], 0.05)
(True, True)
"""

import numpy as np


def _link_unit_vectors(grid):
    # divided by Landlab's own link length, as calc_grad_at_link is: a planar
    # surface's gradient is then recovered exactly even where node coordinates
    # are rounded (hex grids, to about 1e-8)
    tail, head = grid.node_at_link_tail, grid.node_at_link_head
    dx = grid.x_of_node[head] - grid.x_of_node[tail]
    dy = grid.y_of_node[head] - grid.y_of_node[tail]
    return dx / grid.length_of_link, dy / grid.length_of_link


def node_gradient_vectors(grid, gradient_at_link):
    """Least-squares gradient vector ``(gx, gy)`` at every node from link components.

    Only active links count.  Where a node's active links do not span the
    plane (a one-node-wide channel between closed walls) the component across
    them is zero; a node with no active link gets ``(0, 0)``.

    Parameters
    ----------
    grid : landlab ModelGrid
    gradient_at_link : (n_links,) array
        Gradient along each link, tail to head (``grid.calc_grad_at_link``).

    Returns
    -------
    gx, gy : (n_nodes,) arrays
    """
    g = np.asarray(gradient_at_link, dtype=float)
    ex, ey = _link_unit_vectors(grid)
    links = grid.links_at_node
    valid = links >= 0
    safe = np.where(valid, links, 0)
    active = np.zeros(grid.number_of_links, dtype=bool)
    active[grid.active_links] = True
    w = (valid & active[safe]).astype(float)
    ax, ay, s = ex[safe] * w, ey[safe] * w, g[safe] * w
    m = np.empty((grid.number_of_nodes, 2, 2))
    m[:, 0, 0] = np.sum(ax * ax, axis=1)
    m[:, 0, 1] = m[:, 1, 0] = np.sum(ax * ay, axis=1)
    m[:, 1, 1] = np.sum(ay * ay, axis=1)
    b = np.stack([np.sum(ax * s, axis=1), np.sum(ay * s, axis=1)], axis=1)
    sol = np.einsum("nij,nj->ni", np.linalg.pinv(m, rcond=1e-10), b)
    return sol[:, 0], sol[:, 1]


def link_flux_from_node_vectors(grid, qx, qy, out=None):
    """Signed link component of a node vector field, for ``calc_flux_div_at_node``.

    Parameters
    ----------
    grid : landlab ModelGrid
    qx, qy : (n_nodes,) arrays
        Vector components at nodes (only core nodes are read).
    out : (n_links,) array, optional

    Returns
    -------
    (n_links,) array
        ``0.5 (q_tail + q_head) . e_link`` on active links, where a non-core
        end takes the other end's vector; 0 on inactive links and on links
        with no core end.

    Examples
    --------
    >>> import numpy as np
    >>> from landlab import RasterModelGrid
    >>> grid = RasterModelGrid((3, 4))
    >>> q = link_flux_from_node_vectors(grid, np.ones(12), np.zeros(12))
    >>> q[grid.horizontal_links].reshape(3, 3)
    array([[0., 0., 0.],
           [1., 1., 1.],
           [0., 0., 0.]])
    """
    qx = np.asarray(qx, dtype=float)
    qy = np.asarray(qy, dtype=float)
    tail, head = grid.node_at_link_tail, grid.node_at_link_head
    core = np.zeros(grid.number_of_nodes, dtype=bool)
    core[grid.core_nodes] = True
    t_core, h_core = core[tail], core[head]
    tx = np.where(t_core, qx[tail], qx[head])
    ty = np.where(t_core, qy[tail], qy[head])
    hx = np.where(h_core, qx[head], qx[tail])
    hy = np.where(h_core, qy[head], qy[tail])
    ex, ey = _link_unit_vectors(grid)
    flux = 0.5 * ((tx + hx) * ex + (ty + hy) * ey)
    keep = np.zeros(grid.number_of_links, dtype=bool)
    keep[grid.active_links] = True
    keep &= t_core | h_core
    if out is None:
        out = np.empty(grid.number_of_links)
    out[:] = np.where(keep, flux, 0.0)
    return out
