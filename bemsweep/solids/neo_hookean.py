"""A finite-strain neo-Hookean particle on the quadratic tetrahedral mesh, quasi-static.

Model.  The particle is a hyperelastic solid without inertia or body force, in
equilibrium with a load on its surface.  Its stored energy is the mixed neo-Hookean
W(F, p) of :mod:`bemsweep.solids.hyperelastic` (G the shear modulus, 1/K from G and nu,
1/K = 0 at nu = 1/2).  Weak form on the reference body B0 (the volume mesh's nodes):

    int_B0 P(F, p) : grad0 v dV0 = (load) . v      for every displacement test v,
    int_B0 (J - 1 - p / K) q dV0 = 0                 for every pressure test q,

with P = dW/dF.  Two boundary-value problems are offered.

- ``dirichlet``: every surface node prescribed; the reaction R_s = dPi/dx_s (Pi the
  discrete total energy) is the consistent nodal load that holds the surface there.
- ``corner_driven``: only the surface corners prescribed (the fluid's linear density
  lives on the corners); the edge nodes, the interior and the pressure are free, and the
  load is a nominal traction T, continuous and linear on the reference surface (values
  at the corners), plus a uniform pressure lam on the current surface:

      f_q = sum_l (int_S0 psi_q phi_l dS0) T_l + lam int_S psi_q n dS    (every surface node q)

  Equations: internal forces = f at every surface node (the corners' rows decide T),
  = 0 at interior nodes, the pressure equations, and the gauge sum_l T_l . h_l = 0,
  h_l = int_S phi_l n dS on the CURRENT surface, which makes lam the mean normal load.
  The count is square.  The current-surface gauge (``gauge="current"``) is objective: a
  rigid rotation of the corners rotates T and leaves lam unchanged exactly; the brief's
  reference-surface gauge h_l = int_S0 phi_l N0 dS0 (``gauge="reference"``) is not (the
  test measures by how much), so it is kept only to show that.

  lam is a reaction like T: it holds the volume that the corners imply (a uniform
  dilatation of the corners is carried by lam exactly, so the ball under pressure is
  exact in this form too).  Near nu = 1/2 it moves the near-null mode that T's normal
  mean forms with the mean pressure to (lam, mean pressure), of size ~1/K: T and the
  positions no longer feel it (level 2, nu = 0.4999, small strain: T's error 1.2e-2 as
  at nu = 0.3, against 1.3e-1 without lam), lam and the mean pressure carry it.

  At nu = 1/2 lam cannot be kept: a uniform pressure shift loads the surface with
  exactly lam's load (the discrete Piola identity int cof F : grad0 psi_q dV0 =
  int psi_q n dS holds for the quadratic elements with the degree-3 rule), so
  (uniform p, lam) is an exact null vector (smallest singular value 1e-17 against
  5e-3, level 1), and with T's normal mean removed the equations are one short of the
  corner conditions (the left null vector pairs with a general corner motion).  The
  incompressible body therefore has no lam and T keeps its normal mean, which with the
  mean pressure forms the near-null mode (smallest singular value 2.1e-4 at level 1):
  the uniform normal part of T is weakly determined (for a homogeneous state 0.5% of
  the traction at level 1, 3.7% at level 2: it grows like h^-3; it is inert, the
  uniform pressure being free at nu = 1/2) and the rest of T, the positions and the
  volume are not affected.  Plain Newton on that problem fails from the reference
  state (level 2, stretch 1.15), so it is solved on the matrix of a well-conditioned
  neighbour: the volume-free body (pressure rows int (J - 1 - mu) q,
  mu a uniform dilatation, and the gauge on T), bordered by T's normal mean w and the
  row mu = 0 (one extra solve per factorisation).  A cold solve converges the
  volume-free problem first (``relax_volume=True`` stops there: a diagnostic, the body
  then has no bulk stiffness), then the exact one from it; a warm solve goes to the
  exact one directly.

Discretisation.  Taylor-Hood P2-P1: the ten-node tetrahedra of
:mod:`bemsweep.geometry.volume` for the positions (isoparametric, the surface mesh's
curved six-node triangles node for node), continuous linear pressure at the corner nodes
(``VolumeMesh.vertex_indices``).  Why: inf-sup stable, so free of volumetric locking up to
and at nu = 1/2 (the pressure is a field, not a penalty); a single pair of fields (no
F-bar or enhanced strains to stabilise); and the natural partner of the quadratic surface
that the fluid already uses.  The pressure enters linearly (the perturbed Lagrangian),
so 1/K = 0 needs no special case.

Quadrature: a symmetric 8-point degree-3 rule (two 4-point orbits, equal weights,
:func:`degree3_rule`).  Degree 3 is the least for which three identities hold exactly on
the curved quadratic elements, because cof(dx/dxi) . grad_xi N is a cubic in xi: the
patch test (a homogeneous F is reproduced exactly), the discrete Piola identity above,
and int (J - 1) dV0 = V(x) - V0 (the pressure equations hold the exact P2 volume).  It
also integrates the affine elements' small-strain stiffness exactly (degree 2).  The
conical products of :func:`bemsweep.geometry.volume.tet_rule` need 27 (degree 3) or 64
(degree 4) points; ``quadrature_degree`` selects those instead (the test measures the
difference: far below the discretisation error).  Surface integrals of polynomials (the
current area vectors, degree <= 4) use Radon's degree-5 rule; those with the area element
|x_xi x x_eta| (the nominal-traction load, the mass matrices) degree 8, like the fluid's.

Solver.  Newton on the assembled residual with a backtracking line search on the
residual norm (force and gauge rows as they are, pressure rows times G); modified Newton:
the sparse LU (scipy.sparse.linalg.splu) of the last tangent is kept, across calls, while
each step contracts the residual by 1/4 at least, or (up to 0.7, not on the reference
state's LU, which a cold solve would otherwise hand on to the warm ones) while the chord
steps still needed cost fewer solves than a refactorisation (``refactor_cost``, 50
solves: one factorisation takes ~60 solves' time at level 2), and refactored otherwise;
a kept LU is also replaced at the start of a warm call once the solves its warm calls
took beyond a fresh tangent's (FRESH_SOLVES) sum to ``refactor_cost`` (amortised over
the calls: a tangent that has gone stale costs every later call).  Three things make
the chord steps on a kept LU cheap: the gauge row, bilinear in T and x and the largest
part of a stale tangent's residual, is replaced by the current one (Sherman-Morrison,
one solve per factorisation); the chord steps are Anderson-mixed (type II over the
last ANDERSON_DEPTH iterates, least squares in the residual norm: right-preconditioned
GMRES for a linear residual), a mixed step that contracts less than the plain one's
bound giving way to it; and the predictor learns from the converged solves on its LU
(good-Broyden updates of the map from the prescribed change to the state's, low rank,
SECANT_MEMORY of them), so that along a trajectory it lands 5-10x closer.  The kept
factorisation is used in the frame of the current corners (a rigid rotation fitted to
them: the equations are objective), so that a tumbling body keeps it.  A call starts
from the previous solution (``warm``), or from the affine combination of several
(``warm`` a sequence: :meth:`_Problem.warm_state`, an extrapolation along a trajectory),
or from the reference state, with a predictor (the tangent's response to the change of
the prescribed positions); a failed solve is retried in halved increments of the
prescribed motion.  The mixing also keeps RECYCLED_PAIRS secant pairs of earlier calls
on the same LU.  The coupling keeps its LUs in single precision (``lu_precision``,
:class:`_Factor`): half the memory traffic of a solve, which is memory-bound.
Converged: residual norm <= rtol (1e-10; the coupling's: neo_hookean_solid.COUPLING_RTOL)
times the norm of the surface load, or <= atol (1e-13 G |S0|: round-off at small strain).
The sparsity pattern is fixed per mesh and problem: the unknowns are ordered once by a
geometric nested dissection of the nodes and the index arrays that sum element entries
into the CSC data are built once; an assembly is then one bincount.  SuperLU orders the
columns itself (MMD on A^T + A) with a diagonal pivot threshold of 0.001: level 2, LU
fill 2.2-3.6e6 against 4.6-6.0e6 for the nested dissection as given with threshold
0.01 (solves 2.5-3.8 ms against 6.5-7.3 ms, factorisations 0.2-0.4 s against 0.5 s;
residuals of the solves 4e-13 or less, where threshold 0 gives 5e-11 at nu = 1/2).  An element with det F <= 0 at a quadrature
point is never accepted; where no admissible state is found a MeshError names the
element, its least J and where it is.

Units: lengths in a, stresses in mu gamma_dot (G = 1/Ca).
"""

from dataclasses import dataclass

import numba as nb
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from bemsweep.errors import InputError, MeshError
from bemsweep.geometry.volume import tet_rule, tet_shape
from bemsweep.quadrature import triangle_rule
from bemsweep.solids.hyperelastic import (
    bulk_compliance,
    check_poisson_ratio,
    determinant_and_cofactor,
    tangent_coefficients,
)

#: contraction per modified-Newton step below which the factorisation is kept; above it
#: (up to KEEP_SLOW) it is kept while the chord steps that remain cost fewer solves than a
#: refactorisation (``refactor_cost`` solves: a factorisation takes ~100 solves' time at
#: level 2, 75 at level 1)
KEEP_FACTOR = 0.25
KEEP_SLOW = 0.7
#: line-search halvings, and halvings of the prescribed increment, before giving up
MAX_BACKTRACKS = 6
MAX_BISECTIONS = 6
#: the solves of a warm call on a fresh tangent (the predictor and two chord steps): a
#: kept factorisation is replaced when the solves beyond these that its warm calls have
#: taken sum to ``refactor_cost`` (a factorisation's time in solves)
FRESH_SOLVES = 3
#: good-Broyden updates of the predictor kept per factorisation, and the residual after
#: the prediction, over the tolerance, below which a solve teaches it nothing (the miss
#: is then of the size of the converged states' own errors)
SECANT_MEMORY = 8
SECANT_FLOOR = 1e4
#: the warm start's affine combination of equilibria (see _Problem.warm_state): the ridge on
#: its normalised least squares, and the largest weight it may take
EXTRAPOLATION_RIDGE = 1e-6
EXTRAPOLATION_LIMIT = 10.0
#: iterates kept for the Anderson mixing of the chord steps
ANDERSON_DEPTH = 5
#: the chord steps' (state change, residual change) pairs kept across the calls on one
#: factorisation, for the mixing of the next calls' steps (their tangent drifts slowly;
#: level 2 at rtol 1e-8: 3.4-3.9 solves a warm call against 3.8-4.0 without)
RECYCLED_PAIRS = 10
#: the ridge on the mixing's normal equations (unit columns)
MIXING_RIDGE = 1e-10
#: surface rule for integrands with the area element (the fluid projects with degree 8)
SURFACE_DEGREE = 8
#: surface rule exact for the polynomial integrands (area vectors times shape functions)
POLY_DEGREE = 5
#: SuperLU's column ordering and its threshold for keeping the diagonal pivot (level 2:
#: fill 2.2e6 at nu = 0.3 and 2.8e6 at nu = 1/2 against 2.8e6 and 6.6e6 at 0.01, solves
#: accurate to 4e-13; 0 gives 5e-11 at nu = 1/2)
PIVOT_THRESHOLD = 0.001
ORDERING = "MMD_AT_PLUS_A"
#: LU precisions (see _Factor), each with its diagonal pivot threshold: single keeps every
#: diagonal pivot, since its chord steps correct float64 residuals anyway (level 2, nu = 1/2:
#: fill 2.27e6 against 3.19e6 at 0.001, a solve's error 3.0e-6 against 8.9e-6)
LU_PRECISIONS = {"double": (np.float64, PIVOT_THRESHOLD), "single": (np.float32, 0.0)}
_JIT = dict(cache=True, nogil=True, error_model="numpy")


# ---------------------------------------------------------------- reference rules
def degree3_rule():
    """Points (8, 3) and weights (8,) (sum 1/6) of a symmetric rule exact to degree 3 on
    the reference tetrahedron: two orbits (a, a, a, 1 - 3a) of barycentric coordinates,
    equal weights.  With s = a1 + a2 the moment conditions E[l^2] = 1/10, E[l^3] = 1/20
    reduce to 12 s^3 - 18 s^2 + 8.1 s - 1.1 = 0 and a1 a2 = s^2/2 - s/4 + 1/20; of its three
    real roots one gives real a1, a2: a1 = 0.1130, a2 = 0.3289 (every point inside)."""
    for s in np.roots([12.0, -18.0, 8.1, -1.1]).real:
        q = s * s / 2.0 - s / 4.0 + 0.05
        if s * s >= 4.0 * q:
            break
    a = np.sort(np.roots([1.0, -s, q]).real)
    # polish on the moment equations (Newton in double precision)
    m = lambda x, k: (3.0 * x ** k + (1.0 - 3.0 * x) ** k) / 4.0
    d2 = lambda x: (6.0 * x - 6.0 * (1.0 - 3.0 * x)) / 8.0
    d3 = lambda x: (9.0 * x ** 2 - 9.0 * (1.0 - 3.0 * x) ** 2) / 8.0
    for _ in range(3):
        f = np.array([0.5 * (m(a[0], 2) + m(a[1], 2)) - 0.1, 0.5 * (m(a[0], 3) + m(a[1], 3)) - 0.05])
        a = a - np.linalg.solve(np.array([[d2(a[0]), d2(a[1])], [d3(a[0]), d3(a[1])]]), f)
    bary = np.repeat(a, 4)[:, None] * np.ones(4)
    k = np.tile(np.arange(4), 2)
    bary[np.arange(8), k] = 1.0 - 3.0 * np.repeat(a, 4)
    pts = np.ascontiguousarray(bary[:, 1:])
    w = np.full(8, 1.0 / 48.0)
    pts.setflags(write=False)
    w.setflags(write=False)
    return pts, w


def volume_rule(degree):
    """The rule of ``quadrature_degree``: 3 the 8-point symmetric rule, else the conical
    product of :func:`bemsweep.geometry.volume.tet_rule`."""
    return degree3_rule() if degree == 3 else tet_rule(degree)


def _triangle_shapes(points):
    """Six-node shape functions psi (Q, 6), their xi and eta derivatives (Q, 6) and the
    linear hats phi (Q, 3) at reference points (Q, 2) (node order of bemsweep.quadrature)."""
    xi, eta = points[:, 0], points[:, 1]
    L0 = 1.0 - xi - eta
    psi = np.column_stack([L0 * (2 * L0 - 1), xi * (2 * xi - 1), eta * (2 * eta - 1), 4 * L0 * xi, 4 * xi * eta,
                           4 * eta * L0])
    z = np.zeros_like(xi)
    dxi = np.column_stack([1 - 4 * L0, 4 * xi - 1, z, 4 * (L0 - xi), 4 * eta, -4 * eta])
    deta = np.column_stack([1 - 4 * L0, z, 4 * eta - 1, -4 * xi, 4 * xi, 4 * (L0 - eta)])
    return psi, dxi, deta, np.column_stack([L0, xi, eta])


def _cross_matrices(v):
    """[v]_x (..., 3, 3) with [v]_x w = v x w."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1), np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def nested_dissection(adjacency, coords, leaf=4):
    """An elimination order of graph nodes (coords (n, 3)): recursive coordinate
    bisection at the median of the axis with the smallest vertex separator (the nodes of
    one side adjacent to the other), separators last.  Level 2, pivot threshold 0.01:
    LU fill 4.6e6 against 6.6e6 for SuperLU's MMD_AT_PLUS_A at nu = 1/2 (2.8e6 at
    nu = 0.3); at threshold 0.001, which the solver uses, MMD's 2.2-2.8e6 is the least."""
    G = adjacency.tocsr()
    order = []
    stack = [np.arange(G.shape[0])]
    while stack:  # depth first, second half first: separators come after both halves
        idx = stack.pop()
        if isinstance(idx, tuple):
            order.extend(idx[1])
            continue
        if len(idx) <= leaf:
            order.extend(idx)
            continue
        P = coords[idx]
        sub = G[idx][:, idx]
        best = None
        for ax in range(3):
            left = P[:, ax] <= np.median(P[:, ax])
            if left.all() or not left.any():
                continue
            touches_right = sub @ (~left).astype(float) > 0
            touches_left = sub @ left.astype(float) > 0
            for sep in (left & touches_right, ~left & touches_left):
                if best is None or sep.sum() < best[0]:
                    best = (sep.sum(), left, sep)
        if best is None:
            order.extend(idx)
            continue
        _, left, sep = best
        stack.append(("sep", idx[sep]))
        stack.append(idx[~left & ~sep])
        stack.append(idx[left & ~sep])
    return np.asarray(order, dtype=np.int64)


def fitted_rotation(reference, current):
    """The rotation R (3, 3) with R (y - ybar) closest to (x - xbar) in least squares
    (Kabsch), for point sets (n, 3)."""
    a = reference - reference.mean(axis=0)
    b = current - current.mean(axis=0)
    U, _, Vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(U @ Vt))
    return (U @ np.diag([1.0, 1.0, d]) @ Vt).T


# ---------------------------------------------------------------- numba kernels
_coefficients = nb.njit(inline="always", **_JIT)(tangent_coefficients)


@nb.njit(inline="always", **_JIT)
def _gradient(x, tets, dN, e, q, F):
    """F = dx/dX of element e at its quadrature point q, into F (3, 3)."""
    for i in range(3):
        for j in range(3):
            s = 0.0
            for a in range(10):
                s += x[tets[e, a], i] * dN[e, q, a, j]
            F[i, j] = s


@nb.njit(parallel=True, **_JIT)
def _forces_kernel(x, p, tets, ptets, dN, w0, L, G, kinv, fe, rpe, Jq):
    """Element forces int P : grad0 N_a (Nt, 10, 3), pressure residuals
    int (J - 1 - p/K) q_m (Nt, 4) and det F (Nt, Q) (the residual's only per-point
    work; P = c1 F + (p - c1 I1 / (3 J)) cof F)."""
    nt, nq = w0.shape
    for e in nb.prange(nt):
        F = np.empty((3, 3))
        C = np.empty((3, 3))
        P = np.empty((3, 3))
        for a in range(10):
            for i in range(3):
                fe[e, a, i] = 0.0
        for m in range(4):
            rpe[e, m] = 0.0
        for q in range(nq):
            _gradient(x, tets, dN, e, q, F)
            # cofactor columns: f1 x f2, f2 x f0, f0 x f1
            for j in range(3):
                j1, j2 = (j + 1) % 3, (j + 2) % 3
                C[0, j] = F[1, j1] * F[2, j2] - F[2, j1] * F[1, j2]
                C[1, j] = F[2, j1] * F[0, j2] - F[0, j1] * F[2, j2]
                C[2, j] = F[0, j1] * F[1, j2] - F[1, j1] * F[0, j2]
            J = F[0, 0] * C[0, 0] + F[1, 0] * C[1, 0] + F[2, 0] * C[2, 0]
            Jq[e, q] = J
            pq = 0.0
            for m in range(4):
                pq += p[ptets[e, m]] * L[q, m]
            if not J > 0.0:
                continue  # an inverted state: the caller rejects it
            I1 = 0.0
            for i in range(3):
                for j in range(3):
                    I1 += F[i, j] * F[i, j]
            c1 = _coefficients(J, I1, pq, G)[0]
            b = pq - c1 * I1 / (3.0 * J)
            for i in range(3):
                for j in range(3):
                    P[i, j] = w0[e, q] * (c1 * F[i, j] + b * C[i, j])
            for a in range(10):
                for i in range(3):
                    fe[e, a, i] += P[i, 0] * dN[e, q, a, 0] + P[i, 1] * dN[e, q, a, 1] + P[i, 2] * dN[e, q, a, 2]
            r = w0[e, q] * (J - 1.0 - kinv * pq)
            for m in range(4):
                rpe[e, m] += r * L[q, m]


@nb.njit(parallel=True, **_JIT)
def _stretch_kernel(x, tets, dN, out):
    """Largest eigenvalue of C = F^T F at every quadrature point (closed form for a
    symmetric 3x3: the trigonometric solution of the characteristic cubic)."""
    nt, nq = out.shape
    for e in nb.prange(nt):
        F = np.empty((3, 3))
        C = np.empty((3, 3))
        for q in range(nq):
            _gradient(x, tets, dN, e, q, F)
            for i in range(3):
                for j in range(3):
                    C[i, j] = F[0, i] * F[0, j] + F[1, i] * F[1, j] + F[2, i] * F[2, j]
            off = C[0, 1] ** 2 + C[0, 2] ** 2 + C[1, 2] ** 2
            m = (C[0, 0] + C[1, 1] + C[2, 2]) / 3.0
            p2 = (C[0, 0] - m) ** 2 + (C[1, 1] - m) ** 2 + (C[2, 2] - m) ** 2 + 2.0 * off
            if p2 <= 1e-30 * m * m:
                out[e, q] = m
                continue
            pp = np.sqrt(p2 / 6.0)
            b00, b11, b22 = (C[0, 0] - m) / pp, (C[1, 1] - m) / pp, (C[2, 2] - m) / pp
            b01, b02, b12 = C[0, 1] / pp, C[0, 2] / pp, C[1, 2] / pp
            r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
            r = min(1.0, max(-1.0, r))
            out[e, q] = m + 2.0 * pp * np.cos(np.arccos(r) / 3.0)


# ---------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class Equilibrium:
    """What every solve reports.  ``positions`` (N, 3) of all volume nodes (the first Nn
    the surface's); ``pressure`` (Np,) at ``NeoHookeanBody.pressure_nodes``;
    ``iterations`` the linear solves (the predictor included), ``factorisations`` the LU
    factorisations among them; ``least_J`` the least det F over the quadrature points,
    in element ``least_J_element``; ``largest_stretch`` sqrt of the largest eigenvalue
    of C = F^T F there; ``residuals`` the residual norm over the load scale after each
    accepted iterate (the last <= ``tolerance``, likewise relative)."""

    positions: np.ndarray
    pressure: np.ndarray
    iterations: int
    factorisations: int
    least_J: float
    least_J_element: int
    largest_stretch: float
    residuals: tuple
    tolerance: float


@dataclass(frozen=True, eq=False)
class DirichletEquilibrium(Equilibrium):
    """``reaction`` (Nn, 3): the consistent nodal forces dPi/dx_s that hold the surface
    (the external load on the body).  ``volume_mismatch``: at nu = 1/2 the uniform
    dilatation mu in J - 1 = mu that the prescribed surface forces, (V - V0)/V0 (0 for a
    surface that keeps the volume); 0 for a compressible body."""

    reaction: np.ndarray
    volume_mismatch: float


@dataclass(frozen=True, eq=False)
class CornerEquilibrium(Equilibrium):
    """``surface_positions`` (Nn, 3); ``nominal_traction`` T (Nv, 3) at the corners,
    linear on the reference surface; ``uniform_pressure`` lam, the load
    lam int psi n dS on the current surface (0 at nu = 1/2); ``volume_mismatch`` 0,
    except for the volume-free body (nu = 1/2, ``relax_volume``): its (V - V0)/V0.
    ``volume_shift``: the amplitude a of a solve with a ``volume_direction`` w (the corners
    sit at x_c + a w), else 0."""

    surface_positions: np.ndarray
    nominal_traction: np.ndarray
    uniform_pressure: float
    volume_mismatch: float
    volume_shift: float = 0.0


class _Factor:
    """A factorised tangent (unknowns in the problem's nested-dissection order), the
    prescribed-column block B of the same assembly and the state they belong to.  A
    single-precision LU (``lu_precision`` "single") serves chord steps that correct
    float64 residuals, so its rounding (~1e-6 of a solve at level 1) only slows their
    contraction, far less than the tangent's staleness does; there ``refine`` adds one
    float64 correction (iterative refinement: 1e-12 at level 1), for what must be exact."""

    def __init__(self, A, B, z, fixed, perm, precision=LU_PRECISIONS["double"]):
        dtype, pivot_threshold = precision
        self.lu = splu(A.astype(dtype), permc_spec=ORDERING, diag_pivot_thresh=pivot_threshold,
                       options=dict(SymmetricMode=True))
        self.single = dtype != np.float64
        self.A = A
        self.B = B
        self.z = z.copy()
        self.fixed = fixed.copy()
        self.perm = perm
        self.Z = None  # -A^-1 B, dense, once corner_tangent has asked for it
        self._Z_single = None

    @property
    def Z_single(self):
        """Z in float32, for the predictor: Z @ d reads Z from memory (16 MB at level 2, as
        much as a solve), and the prediction needs no more digits than the LU gives."""
        if self._Z_single is None and self.Z is not None:
            self._Z_single = self.Z.astype(np.float32)
        return self._Z_single

    def _lu_solve(self, rhs):
        if not self.single:
            return self.lu.solve(np.ascontiguousarray(rhs))
        # each column scaled to a largest entry of 1: a residual of 1e-9 stays far from float32's underflow
        scale = np.max(np.abs(rhs), axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        return self.lu.solve(np.ascontiguousarray(rhs / scale, dtype=self.lu.L.dtype)).astype(float) * scale

    def solve(self, rhs, refine=False):
        b = rhs[self.perm]
        x = self._lu_solve(b)
        if refine and self.single:
            x += self._lu_solve(b - self.A @ x)
        out = np.empty_like(rhs, dtype=float)
        out[self.perm] = x
        return out

    @property
    def nnz(self):
        return self.lu.L.nnz + self.lu.U.nnz


class _Failure(Exception):
    """Newton found no admissible state: carries the worst state's figures."""

    def __init__(self, why, info):
        super().__init__(why)
        self.why = why
        self.info = info


# ---------------------------------------------------------------- the body
class NeoHookeanBody:
    """The neo-Hookean solid of one particle on a :class:`~bemsweep.geometry.volume.VolumeMesh`
    (reference = ``volume_mesh.nodes``), shear modulus G (units mu gamma_dot) and
    Poisson ratio nu in [0, 1/2].  See the module docstring for the model and the solver;
    ``rtol`` is the residual tolerance relative to the surface load; ``modified`` False
    refactors at every Newton step (plain Newton); ``lu_precision`` "single" keeps its
    LUs in float32 (see _Factor; the coupling's choice), "double" solves to round-off."""

    def __init__(self, volume_mesh, shear_modulus, poisson_ratio, *, quadrature_degree=3, gauge="current",
                 rtol=1e-10, max_iterations=40, modified=True, refactor_cost=50, relax_volume=False,
                 lu_precision="double"):
        self.mesh = volume_mesh
        self.surface = volume_mesh.surface
        self.shear_modulus = float(shear_modulus)
        self.poisson_ratio = check_poisson_ratio(poisson_ratio)
        self.kinv = bulk_compliance(self.shear_modulus, self.poisson_ratio)
        if gauge not in ("current", "reference"):
            raise InputError(f"gauge {gauge!r}: must be current or reference")
        self.gauge = gauge
        if lu_precision not in LU_PRECISIONS:
            raise InputError(f"lu_precision {lu_precision!r}: must be one of {', '.join(LU_PRECISIONS)}")
        self.factor_precision = LU_PRECISIONS[lu_precision]  # (dtype, pivot threshold)
        self.rtol = float(rtol)
        self.max_iterations = int(max_iterations)
        self.modified = bool(modified)
        self.relax_volume = bool(relax_volume)
        self.refactor_cost = float(refactor_cost)
        self.quadrature_degree = int(quadrature_degree)

        m = volume_mesh
        self.n_nodes = len(m.nodes)
        self.n_surface = len(self.surface.nodes)
        self.n_corners = self.surface.n_vertices
        self.pressure_nodes = m.vertex_indices
        pmap = np.full(self.n_nodes, -1)
        pmap[self.pressure_nodes] = np.arange(len(self.pressure_nodes))
        self.n_pressure = len(self.pressure_nodes)
        self._tets = np.ascontiguousarray(m.tets, dtype=np.int64)
        self._ptets = np.ascontiguousarray(pmap[m.tets[:, :4]], dtype=np.int64)

        # reference geometry at the volume quadrature points
        pts, w = volume_rule(self.quadrature_degree)
        Nxi, dNxi = tet_shape(pts)
        J0 = np.einsum("eai,qaj->eqij", m.element_nodes, dNxi)
        det0, cof0 = determinant_and_cofactor(J0)
        if not np.all(det0 > 0):
            e = int(np.argmin(det0.min(axis=1)))
            raise MeshError(f"neo-Hookean solid: reference element {e} is inverted (det J = {det0[e].min():.3g})")
        # grad0 N_a = J0^-T grad_xi N_a
        self._dN = np.ascontiguousarray(np.einsum("qaj,eqij->eqai", dNxi, cof0 / det0[..., None, None]))
        self._w0 = np.ascontiguousarray(det0 * w)
        self._L = np.ascontiguousarray(np.column_stack([1.0 - pts.sum(axis=1), pts]))  # P1 pressure shapes (Q, 4)
        self._Xq = np.einsum("eai,qa->eqi", m.element_nodes, Nxi)
        self._dNxi = dNxi
        self._wref = np.asarray(w)
        self._force_index = (3 * self._tets[:, :, None] + np.arange(3)).reshape(-1)
        self._pw = np.einsum("eq,qm,qn->emn", self._w0, self._L, self._L)  # int q_m q_n dV0 per element
        vq = np.einsum("eq,qm->em", self._w0, self._L)
        self._pressure_volumes = np.bincount(self._ptets.ravel(), vq.ravel(), minlength=self.n_pressure)
        self.reference_volume = float(self._w0.sum())

        # surface: the polynomial rule (area vectors) and the area-element rule
        el = self.surface.elements
        self._el = el
        Xs = self.surface.element_nodes
        pp, pw = triangle_rule(POLY_DEGREE)
        self._psi, self._dxi, self._deta, self._phi = _triangle_shapes(pp)
        self._pw_s = np.asarray(pw)
        self._wpsi = self._pw_s[:, None] * self._psi  # (Q, 6)
        self._wphi = self._pw_s[:, None] * self._phi  # (Q, 3)
        sp_, sw = triangle_rule(SURFACE_DEGREE)
        psi8, dxi8, deta8, phi8 = _triangle_shapes(sp_)
        self._dxi8, self._deta8, self._phi8, self._sw8 = dxi8, deta8, phi8, np.asarray(sw)
        self._phi8_pairs = np.einsum("qk,ql->qkl", phi8, phi8).reshape(len(sw), 9)
        dA0 = self._area_elements(Xs)
        self.reference_area = float(dA0.sum())
        # int_S0 psi_a phi_l dS0 per element (Ne, 6, 3): the nominal traction's load
        self._mpsi = np.einsum("eq,qa,ql->eal", dA0, psi8, phi8)
        tri = el[:, :3]
        self._load_matrix = sp.csr_matrix(
            (self._mpsi.ravel(), (np.repeat(el, 3, axis=1).ravel(), np.tile(tri, 6).ravel())),
            shape=(self.n_surface, self.n_corners))
        self._mass_rows = np.repeat(tri, 3, axis=1).ravel()
        self._mass_cols = np.tile(tri, 3).ravel()
        self._mass_ref = self._mass(dA0)
        self._g_index = (3 * el[:, :, None] + np.arange(3)).reshape(-1)
        self._h_index = (3 * tri[:, :, None] + np.arange(3)).reshape(-1)
        self._n0 = self._corner_vectors(Xs)  # int phi_l N0 dS0 (Nv, 3)
        self.atol = 1e-13 * self.shear_modulus * self.reference_area
        self._systems = {}

    # ------------------------------------------------------------ surface helpers
    def _area_elements(self, xs_el):
        """|x_xi x x_eta| w at the degree-8 rule's points (Ne, Q)."""
        t0 = np.matmul(self._dxi8, xs_el)
        t1 = np.matmul(self._deta8, xs_el)
        return np.linalg.norm(np.cross(t0, t1), axis=2) * self._sw8

    def _mass(self, dA):
        """The linear-density mass matrix int phi_k phi_l dS (Nv, Nv), area weights dA (Ne, Q)."""
        local = dA @ self._phi8_pairs  # (Ne, 9): int phi_k phi_l dS per element
        return sp.csc_matrix((local.ravel(), (self._mass_rows, self._mass_cols)), shape=(self.n_corners,) * 2)

    def _area_vectors(self, xs_el):
        """x_xi, x_eta and x_xi x x_eta at the polynomial rule's points (Ne, Q, 3)."""
        t0 = np.matmul(self._dxi, xs_el)
        t1 = np.matmul(self._deta, xs_el)
        return t0, t1, np.cross(t0, t1)

    def _corner_vectors(self, xs_el, a=None):
        """h_l = int phi_l n dS on the surface of element nodes ``xs_el`` (Nv, 3): exact
        (a cubic)."""
        if a is None:
            a = self._area_vectors(xs_el)[2]
        loc = np.matmul(self._wphi.T, a)  # (Ne, 3, 3)
        return np.bincount(self._h_index, loc.ravel(), minlength=3 * self.n_corners).reshape(-1, 3)

    def _pressure_load(self, a):
        loc = np.matmul(self._wpsi.T, a)  # (Ne, 6, 3)
        return np.bincount(self._g_index, loc.ravel(), minlength=3 * self.n_surface).reshape(-1, 3)

    def pressure_load(self, surface_positions):
        """g_q = int psi_q n dS on the current surface (Nn, 3): the nodal load of a unit
        uniform pressure (exact, a quartic)."""
        return self._pressure_load(self._area_vectors(np.asarray(surface_positions, float)[self._el])[2])

    def nodal_load(self, traction):
        """f_q = sum_l (int psi_q phi_l dS0) T_l (Nn, 3) of a nominal corner traction (Nv, 3)."""
        return self._load_matrix @ np.asarray(traction, float)

    def volume(self, positions):
        """Volume of the P2 body at node ``positions`` (N, 3): det(dx/dxi) is a cubic, so
        the degree-3 rule is exact."""
        x = np.asarray(positions, float)[self.mesh.tets]
        Jx = np.einsum("eai,qaj->eqij", x, self._dNxi)
        return float((np.linalg.det(Jx) @ self._wref).sum())

    def cauchy_traction(self, surface_positions, nominal_traction, uniform_pressure):
        """The Cauchy traction t (Nv, 3), linear on the CURRENT six-node surface, whose load
        equals the body's: M_cur t = int_S0 phi T dS0 + lam int_S phi n dS (the L2
        projection; M_cur the linear mass matrix of the current surface, degree-8 rule as
        ``Mesh.moved(x).rule(8)``).  The density the fluid's boundary integral equation sees."""
        xs_el = np.asarray(surface_positions, float)[self._el]
        rhs = self._mass_ref @ np.asarray(nominal_traction, float)
        if uniform_pressure != 0.0:
            rhs = rhs + uniform_pressure * self._corner_vectors(xs_el)
        return splu(self._mass(self._area_elements(xs_el))).solve(rhs)

    # ------------------------------------------------------------ volume kernels
    def _internal(self, x, p):
        """Assembled internal forces (N, 3), pressure residuals (Np,) and J (Nt, Q)."""
        nt, nq = self._w0.shape
        fe = np.empty((nt, 10, 3))
        rpe = np.empty((nt, 4))
        J = np.empty((nt, nq))
        _forces_kernel(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(p, dtype=float), self._tets,
                       self._ptets, self._dN, self._w0, self._L, self.shear_modulus, self.kinv, fe, rpe, J)
        fn = np.bincount(self._force_index, fe.ravel(), minlength=3 * self.n_nodes).reshape(-1, 3)
        rpn = np.bincount(self._ptets.ravel(), rpe.ravel(), minlength=self.n_pressure)
        return fn, rpn, J

    def element_matrices(self, x, p):
        """Element tangents (Nt, 34, 34), local order (node a, component i) then the four
        pressures: [[int grad0 N_a A grad0 N_b, int cof F grad0 N_a q_m], [sym, -int q q / K]]
        with A = dP/dF in its four-product form (hyperelastic.tangent_coefficients)."""
        xe = np.asarray(x, float)[self._tets]
        F = np.einsum("eai,eqaj->eqij", xe, self._dN)
        J, cof = determinant_and_cofactor(F)
        Jc = np.where(J > 0, J, 1.0)  # an inverted state is never assembled; keep it finite
        H = cof / Jc[..., None, None]
        pq = np.asarray(p, float)[self._ptets] @ self._L.T
        I1 = np.einsum("eqij,eqij->eq", F, F)
        c1, c2, c3, c4 = tangent_coefficients(Jc, I1, pq, self.shear_modulus)
        w = self._w0
        nt, nq = J.shape
        X = np.einsum("eqij,eqaj->eqai", F, self._dN).reshape(nt, nq, 30)  # F grad0 N_a
        Y = np.einsum("eqij,eqaj->eqai", H, self._dN).reshape(nt, nq, 30)  # F^-T grad0 N_a
        Kxy = np.matmul((Y * (w * c2)[..., None]).transpose(0, 2, 1), X)
        Kuu = Kxy + Kxy.transpose(0, 2, 1)
        Kuu += np.matmul((Y * (w * c3)[..., None]).transpose(0, 2, 1), Y)
        K4 = np.matmul((Y * (w * c4)[..., None]).transpose(0, 2, 1), Y).reshape(nt, 10, 3, 10, 3)
        Kuu += K4.transpose(0, 1, 4, 3, 2).reshape(nt, 30, 30)  # H_iL H_kJ: the components swap
        lap = np.einsum("eq,eqaj,eqbj->eab", w * c1, self._dN, self._dN)
        Kuu.reshape(nt, 10, 3, 10, 3)[:, :, np.arange(3), :, np.arange(3)] += lap[None]
        K = np.empty((nt, 34, 34))
        K[:, :30, :30] = Kuu
        Kup = np.einsum("eqn,qm->enm", Y * (w * Jc)[..., None], self._L)
        K[:, :30, 30:] = Kup
        K[:, 30:, :30] = Kup.transpose(0, 2, 1)
        K[:, 30:, 30:] = -self.kinv * self._pw
        return K

    def least_J(self, J):
        """(least J, element, quadrature point) of J (Nt, Q)."""
        e, q = np.unravel_index(int(np.argmin(J)), J.shape)
        return float(J[e, q]), int(e), int(q)

    def largest_stretch(self, positions):
        """sqrt of the largest eigenvalue of C = F^T F over the quadrature points."""
        out = np.empty(self._w0.shape)
        _stretch_kernel(np.ascontiguousarray(positions, dtype=float), self._tets, self._dN, out)
        return float(np.sqrt(out.max()))

    def where(self, element, point):
        """Reference position of quadrature point ``point`` of ``element``."""
        return self._Xq[element, point]

    # ------------------------------------------------------------ the two problems
    def _system(self, kind):
        if kind not in self._systems:
            self._systems[kind] = {"dirichlet": _Dirichlet, "corner": _Corner}[kind](self)
        return self._systems[kind]

    def dirichlet(self, surface_positions, warm=None, mean_pressure=0.0):
        """:class:`DirichletEquilibrium` with every surface node at ``surface_positions``
        (Nn, 3).  ``warm``: a previous DirichletEquilibrium of this body to start from, or
        a sequence of them, newest last (:meth:`_Problem.warm_state`).
        ``mean_pressure``: at nu = 1/2 the volume mean of p, which the displacement leaves
        free (the reaction carries it as a uniform pressure load)."""
        xs = np.asarray(surface_positions, float)
        if xs.shape != (self.n_surface, 3):
            raise InputError(f"surface positions: shape {xs.shape}, need ({self.n_surface}, 3)")
        return self._system("dirichlet").solve(xs.reshape(-1), warm, mean_pressure=float(mean_pressure))

    def corner_driven(self, corner_positions, warm=None, volume_direction=None):
        """:class:`CornerEquilibrium` with the surface corners at ``corner_positions``
        (Nv, 3); see the module docstring.  ``warm``: a previous CornerEquilibrium, or a
        sequence of them, newest last, to extrapolate from (:meth:`_Problem.warm_state`).

        ``volume_direction`` w (Nv, 3), the volume-free body only (nu = 1/2,
        ``relax_volume``): the corners sit instead at x_c + a w, with the amplitude a
        (``volume_shift`` of the result) such that the volume is the reference one
        (mu = 0 to round-off: the row is linear in the bordered unknowns): one more
        unknown and row, bordered on the same factorisation (one solve per
        factorisation and call, none where the dense corner tangent is kept), in place
        of a secant search over calls.  A callable w(surface positions (Nn, 3)) ->
        (Nv, 3) is evaluated once: at the warm start with its corners moved to x_c (so
        that the prediction and the shift's response to the corners share one solve),
        or at the converged volume-free solution of a cold solve."""
        xc = np.asarray(corner_positions, float)
        if xc.shape != (self.n_corners, 3):
            raise InputError(f"corner positions: shape {xc.shape}, need ({self.n_corners}, 3)")
        return self._system("corner").solve(xc.reshape(-1), warm, volume_direction=volume_direction)

    def corner_tangent(self, eq, fresh=True):
        """Linearisation of :meth:`corner_driven` at ``eq``: (dT/dx_c (3Nv, 3Nv),
        dx_s/dx_c (3Nn, 3Nv), dlam/dx_c (3Nv,)), rows and columns flat (node, component).
        One sparse solve with 3Nv right-hand sides on the tangent at ``eq`` (``fresh``;
        otherwise on the kept factorisation, rotated to eq's frame, as a W-method may)."""
        return self._system("corner").tangent(eq, fresh)

    def stats(self, kind="corner"):
        """Sizes of a problem: unknowns, nonzeros of the tangent and of its kept LU."""
        s = self._system(kind)
        return dict(unknowns=s.n, tangent_nnz=s.A_struct[3],
                    lu_nnz=s.factor.nnz if s.factor is not None else None)


# ---------------------------------------------------------------- problem machinery
class _Problem:
    """Unknowns z, equations r(z; fixed) = 0 and the fixed sparsity of one boundary-value
    problem.  A subclass sets ``fixed_nodes``; ``row_of`` (N, 3), the equation of each
    node force (-1: none); ``col_of`` (N, 3), the unknown of each position (-1: fixed);
    ``p0``, the first pressure unknown; ``n``; ``objective`` (the factorisation may be
    rotated); ``anchor`` (n,) the node of each unknown (-1: none, ordered last); and the
    extra entries beyond the elements' (``extra_pattern``, values in ``extra_values``).
    Rows and unknowns share indices; x and T unknowns are the first p0 entries, three
    per node."""

    def __init__(self, body):
        self.body = b = body
        self.fixed_dof = np.full((b.n_nodes, 3), -1)
        self.fixed_dof[self.fixed_nodes] = np.arange(3 * len(self.fixed_nodes)).reshape(-1, 3)
        self.n_fixed = 3 * len(self.fixed_nodes)
        tets = b._tets
        pidx = self.p0 + b._ptets
        rows = np.hstack([self.row_of[tets].reshape(-1, 30), pidx])
        cols = np.hstack([self.col_of[tets].reshape(-1, 30), pidx])
        fcols = np.hstack([self.fixed_dof[tets].reshape(-1, 30), np.full_like(pidx, -1)])
        R = np.repeat(rows[:, :, None], 34, axis=2).ravel()
        C = np.repeat(cols[:, None, :], 34, axis=1).ravel()
        FC = np.repeat(fcols[:, None, :], 34, axis=1).ravel()
        er, ec, efc = self.extra_pattern()
        rows, cols, fcols = np.concatenate([R, er]), np.concatenate([C, ec]), np.concatenate([FC, efc])
        self.perm = self._ordering()
        pos = np.empty(self.n, dtype=np.int64)
        pos[self.perm] = np.arange(self.n)
        ok = (rows >= 0) & (cols >= 0)
        self.slots_A, self.A_struct = self._csc(np.where(ok, pos[rows], -1), np.where(ok, pos[cols], -1), self.n,
                                                self.n)
        self.slots_B, self.B_struct = self._csc(rows, fcols, self.n, self.n_fixed)
        self.factor = None  # the latest factorisation (of any state)
        self.excess = 0.0  # the solves its warm calls took beyond a fresh tangent's FRESH_SOLVES, summed
        self.reference_factor = None
        self._recycle = (None, [])  # (factorisation, its recycled secant pairs)

    def _ordering(self):
        b = self.body
        m = b.mesh
        k = 10
        r = np.repeat(m.tets, k, axis=1).ravel()
        c = np.tile(m.tets, (1, k)).ravel()
        adj = sp.csr_matrix((np.ones(len(r)), (r, c)), shape=(b.n_nodes,) * 2)
        rank = np.empty(b.n_nodes, dtype=np.int64)
        rank[nested_dissection(adj, m.nodes)] = np.arange(b.n_nodes)
        key = np.where(self.anchor >= 0, rank[np.maximum(self.anchor, 0)], b.n_nodes)
        return np.lexsort((np.arange(self.n), key))  # within a node: its x (or T), then its pressure

    @staticmethod
    def _csc(rows, cols, n, m):
        ok = (rows >= 0) & (cols >= 0)
        keys = cols[ok].astype(np.int64) * n + rows[ok]
        ukeys, inv = np.unique(keys, return_inverse=True)
        slots = np.full(len(rows), len(ukeys))  # entries without a place go to a last, dropped bin
        slots[ok] = inv.ravel()
        indices = (ukeys % n).astype(np.int32)
        indptr = np.searchsorted(ukeys // n, np.arange(m + 1)).astype(np.int32)
        return slots, (indices, indptr, (n, m), len(ukeys))

    @staticmethod
    def _build(slots, struct, values):
        indices, indptr, shape, nnz = struct
        return sp.csc_matrix((np.bincount(slots, values, minlength=nnz + 1)[:nnz], indices, indptr), shape=shape)

    # ------------------------------------------------------------ pieces
    def norm(self, r):
        """Residual norm: force (and gauge) rows as they are, pressure rows times G."""
        b = self.body
        rp = r[self.p0:self.p0 + b.n_pressure]
        return float(np.sqrt(r[:self.p0] @ r[:self.p0] + b.shear_modulus ** 2 * (rp @ rp)
                             + r[self.p0 + b.n_pressure:] @ r[self.p0 + b.n_pressure:]))

    def _tangents(self, z, fixed):
        """A (n, n) in the nested-dissection order and B (n, n_fixed) at a state: one
        bincount each over the element and surface entries."""
        x, p = self.positions(z, fixed), z[self.p0:self.p0 + self.body.n_pressure]
        values = np.concatenate([self.body.element_matrices(x, p).ravel(), self.extra_values(z, fixed)])
        return self._build(self.slots_A, self.A_struct, values), self._build(self.slots_B, self.B_struct, values)

    def factorise(self, z, fixed):
        return _Factor(*self._tangents(z, fixed), z, fixed, self.perm, self.body.factor_precision)

    def linearise_at(self, z, fixed):
        """The state the next chord solves linearise about (a subclass may update rows
        of the kept factorisation to it)."""

    def assemble(self, z, fixed):
        """The tangent A and B at a state, A in the logical order (tests, diagnostics)."""
        A, B = self._tangents(z, fixed)
        pos = np.empty(self.n, dtype=np.int64)
        pos[self.perm] = np.arange(self.n)
        return A[pos][:, pos], B

    def rotation(self, factor, fixed):
        """The rotation from the factorisation's frame to that of ``fixed`` (None: keep)."""
        if not self.objective:
            return None
        R = fitted_rotation(factor.fixed.reshape(-1, 3), fixed.reshape(-1, 3))
        return None if np.allclose(R, np.eye(3), rtol=0, atol=1e-14) else R

    def _rotate(self, v, R):
        """Q v: the x and T entries (the first p0, three per node) rotated by R."""
        if R is None:
            return v
        out = v.copy()
        out[:self.p0] = (v[:self.p0].reshape(-1, 3, *v.shape[1:]).swapaxes(1, -1) @ R.T).swapaxes(1, -1).reshape(
            self.p0, *v.shape[1:])
        return out

    def _solve(self, factor, R, rhs):
        """A^-1 rhs with A the current tangent approximated by Q A_f Q^T."""
        if R is None:
            return factor.solve(rhs)
        return self._rotate(factor.solve(self._rotate(rhs, R.T)), R)

    def _predict(self, factor, R, dfix, z=None, fixed=None):
        """-A^-1 B dfix, the tangent's response to a change of the prescribed positions
        (z, fixed: the state it starts from and the target, for a subclass); dfix
        (n_fixed,) or (n_fixed, k), columns in one solve."""
        d = dfix if R is None else np.einsum("nik,ij->njk", dfix.reshape(len(dfix) // 3, 3, -1), R).reshape(
            dfix.shape)  # Q_f^T dfix
        if factor.Z is not None:  # float32 throughout (a float64 d would have numpy cast Z up)
            dz = (factor.Z_single @ d.astype(np.float32)).astype(float)
        else:
            dz = -factor.solve(factor.B @ d)
        return self._rotate(dz, R)

    # ------------------------------------------------------------ the solve
    def solve(self, fixed, warm, **kw):
        self.prepare(**kw)
        b = self.body
        stats = dict(factorisations=0, iterations=0)
        if warm is not None and not isinstance(warm, Equilibrium):
            warm = list(warm) or None
        if warm is None:
            z0, fixed0 = self.reference_state()
            if self.reference_factor is None:
                self.reference_factor = self.factorise(z0, fixed0)
                stats["factorisations"] += 1
            factor = self.reference_factor
        else:
            z0, fixed0 = self.warm_state(warm, fixed)
            if self.factor is None or (b.modified and self.excess >= b.refactor_cost):
                # the solves the kept factorisation has cost beyond a fresh one's pay for a new one
                self.factor = self.factorise(z0, fixed0)
                self.excess = 0.0
                stats["factorisations"] += 1
            factor = self.factor
        history = []
        try:
            z, cur, factor, info = self._run(self.stages(warm), z0, fixed0, fixed, factor, stats, history)
        except MeshError:
            if warm is None or self.fallback is None:
                raise
            z, cur, factor, info = self._run(self.fallback, z0, fixed0, fixed, factor, stats, history)
        if factor is not self.factor:
            self.excess = 0.0
        if warm is not None:
            self.excess += max(0, stats["iterations"] - FRESH_SOLVES)
        self.factor = factor
        x = self.positions(z, cur)
        J, e, _ = info["least_J"]
        return self.result(z, cur, info, dict(
            positions=x, iterations=stats["iterations"], factorisations=stats["factorisations"], least_J=J,
            least_J_element=e, largest_stretch=b.largest_stretch(x), residuals=tuple(history),
            tolerance=info["tol"] / info["scale"] if info["scale"] > 0 else np.inf))

    def warm_state(self, warm, fixed):
        """Where a warm solve starts: the state of an equilibrium, or of several (newest
        last) the affine combination sum a_k z_k (sum a_k = 1) whose prescribed positions
        come closest to ``fixed`` (least squares, EXTRAPOLATION_RIDGE): along a trajectory
        that extrapolates the solution to the curve's order in the prescribed motion,
        and the predictor then carries only what lies off the equilibria's span (level 2,
        four equilibria: the residual after the prediction 1.6e-4 of the load against
        4.4e-3 from the newest alone).  Weights beyond EXTRAPOLATION_LIMIT (equilibria
        too alike to span anything) fall back to the newest."""
        if isinstance(warm, Equilibrium):
            return self.state_of(warm)
        states = [self.state_of(w) for w in warm]
        z, f = states[-1]
        if len(states) == 1:
            return z, f
        D = np.column_stack([s[1] - f for s in states[:-1]])
        size = np.linalg.norm(D, axis=0)
        if not np.all(size > 0):
            return z, f
        Dn = D / size
        beta = np.linalg.solve(Dn.T @ Dn + EXTRAPOLATION_RIDGE * np.eye(len(size)), Dn.T @ (fixed - f)) / size
        a = np.append(beta, 1.0 - beta.sum())
        if not np.max(np.abs(a)) <= EXTRAPOLATION_LIMIT:
            return z, f
        return (sum(ak * s[0] for ak, s in zip(a, states)), sum(ak * s[1] for ak, s in zip(a, states)))

    #: the stages of a solve (see _Corner), and those of a retry after a failed warm solve
    fallback = None

    def stages(self, warm):
        return ("main",)

    def note(self, z):
        """More of a failure's message, from the last converged state."""
        return ""

    def _run(self, stages, z, cur, fixed, factor, stats, history):
        for stage in stages:
            self.stage = stage
            z, cur, factor, info = self._march(z, cur, fixed, factor, stats, history)
        return z, cur, factor, info

    def _march(self, z, cur, fixed, factor, stats, history):
        """Newton to ``fixed`` in increments of the prescribed motion, halved on failure
        (a stage without motion has one try)."""
        b = self.body
        fixed0 = cur
        moving = bool(np.any(fixed != fixed0))
        done, step = 0.0, 1.0
        while done < 1.0:
            s = min(1.0, done + step)
            target = fixed0 + s * (fixed - fixed0)
            try:
                z, factor, info = self._newton(z, cur, target, factor, stats, history)
            except _Failure as fail:
                step *= 0.5
                if not moving or step < 0.5 ** MAX_BISECTIONS:
                    J, e, q = fail.info["least_J"]
                    X = b.where(e, q)
                    where = f"at {100 * s:.0f}% of the prescribed motion" if moving else f"in stage {self.stage}"
                    raise MeshError(
                        f"neo-Hookean solid: {fail.why} {where}; least J = {J:.3g} in element {e} (quadrature "
                        f"point {q}, reference X = ({X[0]:.3f}, {X[1]:.3f}, {X[2]:.3f})){self.note(z)}") from None
                continue  # from the last converged state, with the factorisation it had
            cur, done = target, s
            step = min(2.0 * step, 1.0)
        return z, cur, factor, info

    def _newton(self, z, old_fixed, fixed, factor, stats, history):
        """(Modified) Newton from (z, old_fixed) to the prescribed ``fixed``: the
        predictor, then steps on the kept factorisation while they contract the residual
        by KEEP_FACTOR, full Newton steps with a line search otherwise."""
        b = self.body
        dfix = fixed - old_fixed
        if self.objective and np.any(dfix):
            # the rigid motion fitted to the prescribed nodes moves the solution exactly
            c0 = old_fixed.reshape(-1, 3).mean(axis=0)
            c1 = fixed.reshape(-1, 3).mean(axis=0)
            R0 = fitted_rotation(old_fixed.reshape(-1, 3), fixed.reshape(-1, 3))
            z = self.moved(z, R0, c0, c1)
            dfix = fixed - ((old_fixed.reshape(-1, 3) - c0) @ R0.T + c1).reshape(-1)
        R = self.rotation(factor, fixed)
        predicted = None
        if np.any(dfix):
            d = dfix if R is None else (dfix.reshape(-1, 3) @ R).reshape(-1)  # Q^T dfix
            dz = self._predict(factor, R, dfix, z, fixed) + self._rotate(self._secant(factor, d), R)
            predicted = (z, d, self._rotate(dz, None if R is None else R.T), factor)
            z = z + dz
            stats["iterations"] += 1
        r, info = self.residual(z, fixed)
        if info["inverted"]:
            raise _Failure("the predicted state inverts an element", info)
        norm = self.norm(r)
        history.append(norm / info["scale"] if info["scale"] > 0 else 0.0)
        if predicted is not None and not norm > SECANT_FLOOR * info["tol"]:
            predicted = None  # a miss within the tolerance's reach: nothing to learn from it
        fresh = False
        first = stats["iterations"]
        kept = []  # (z, W r, f = -A_f^-1 r) of the iterates on this factorisation: the Anderson mixing's memory
        recycled = self._recycled(factor)
        while norm > info["tol"]:
            if stats["iterations"] - first >= b.max_iterations:
                raise _Failure(f"Newton did not converge in {b.max_iterations} iterations", info)
            if fresh or b.modified:
                self.linearise_at(z, fixed)
                f = -self._solve(factor, R, r)
                stats["iterations"] += 1
                wr = self.weights * r
                dz = self._mixed(kept, z, wr, f, recycled) if (kept or recycled) and b.modified and not fresh else f
                zt = z + dz
                rt, it_info = self.residual(zt, fixed)
                nt = np.inf if it_info["inverted"] else self.norm(rt)
                if dz is not f and not nt <= KEEP_FACTOR * norm:  # the mixed step did not pay: the chord step
                    kept = []
                    recycled = []
                    dz = f
                    zt = z + dz
                    rt, it_info = self.residual(zt, fixed)
                    nt = np.inf if it_info["inverted"] else self.norm(rt)
                if nt <= KEEP_FACTOR * norm or (fresh and nt <= (1.0 - 1e-4) * norm) or (factor is not self.reference_factor and self._keep(nt, norm, info)):
                    kept = (kept + [(z, wr, f)])[-ANDERSON_DEPTH:] if not fresh else []
                    z, r, norm, info, fresh = zt, rt, nt, it_info, False
                    history.append(norm / info["scale"])
                    continue
                if fresh:  # a fresh tangent and no plain descent: backtrack along this step
                    z, r, norm, info = self._line_search(z, dz, norm, fixed, factor)
                    history.append(norm / info["scale"])
                    fresh = False
                    continue
            kept = []
            # the kept factorisation contracts too little: refactor here
            factor = self.factorise(z, fixed)
            recycled = []
            R = None
            stats["factorisations"] += 1
            fresh = True
        if RECYCLED_PAIRS and factor is self._recycle[0]:
            pairs = [(kept[j + 1][0] - kept[j][0] + kept[j + 1][2] - kept[j][2], kept[j + 1][1] - kept[j][1])
                     for j in range(len(kept) - 1)]
            self._recycle = (factor, (self._recycle[1] + pairs)[-RECYCLED_PAIRS:])
        if predicted is not None and predicted[3] is factor:
            z0, d, dz, _ = predicted
            self._learn(factor, d, self._rotate(z - z0, None if R is None else R.T) - dz)
        return z, factor, info

    @property
    def weights(self):
        """The residual norm's row weights: 1, G at the pressure rows."""
        if getattr(self, "_weights", None) is None or len(self._weights) != self.n_state:
            w = np.ones(self.n_state)
            w[self.p0:self.p0 + self.body.n_pressure] = self.body.shear_modulus
            self._weights = w
        return self._weights

    def _recycled(self, factor):
        """The pairs kept from earlier calls on ``factor`` (a new factorisation starts none)."""
        if self._recycle[0] is not factor or (self._recycle[1] and len(self._recycle[1][0][1]) != self.n_state):
            self._recycle = (factor, [])
        return list(self._recycle[1])

    @staticmethod
    def _mixed(kept, z, wr, f, recycled=()):
        """The Anderson (type II) step from z: z_k + f_k - (dZ + dF) g with g minimising
        |W (r_k - dR g)| over the differences of the kept iterates and this one, and the
        ``recycled`` pairs (dZ + dF, dR) of earlier calls on this factorisation (for a
        linear residual, right-preconditioned GMRES on the kept factorisation, its Krylov
        space recycled)."""
        zs = [k[0] for k in kept] + [z]
        rs = [k[1] for k in kept] + [wr]
        fs = [k[2] for k in kept] + [f]
        dR = np.column_stack([p[1] for p in recycled] + [rs[j + 1] - rs[j] for j in range(len(kept))])
        # least squares by the normal equations of the unit columns, with a ridge for the
        # nearly parallel ones (a tenth of lstsq's time; a poor step is caught by its caller)
        size = np.linalg.norm(dR, axis=0)
        size[size == 0] = 1.0
        unit = dR / size
        g = np.linalg.solve(unit.T @ unit + MIXING_RIDGE * np.eye(len(size)), unit.T @ wr) / size
        dZ = np.column_stack([p[0] for p in recycled] + [zs[j + 1] - zs[j] + fs[j + 1] - fs[j] for j in range(len(kept))])
        return f - dZ @ g

    def _secant(self, factor, d):
        """The predictor's learnt correction at a prescribed change d (factor frame): the
        low-rank sum u_j (v_j . d) of good-Broyden updates of the map dfix -> dz, learnt
        from the converged solves on this factorisation (a trajectory's increments are
        alike, so its states' predictions improve past the kept tangent's)."""
        pairs = self._pairs(factor)
        out = np.zeros(self.n_state)
        for u, v in pairs:
            out += u * (v @ d)
        return out

    def _pairs(self, factor):
        if getattr(self, "_secants", None) is None or self._secants[0] is not factor \
                or self._secants[1] != self.n_state:
            self._secants = (factor, self.n_state, [])
        return self._secants[2]

    def _learn(self, factor, d, miss):
        """One good-Broyden update: the prediction missed the converged change by ``miss``
        (factor frame) at the prescribed change d."""
        pairs = self._pairs(factor)
        if SECANT_MEMORY == 0:
            return
        pairs.append((miss / (d @ d), d.copy()))
        del pairs[:-SECANT_MEMORY]

    def _keep(self, nt, norm, info):
        """Keep a factorisation that contracts by less than KEEP_FACTOR while the chord
        steps still needed at that rate cost fewer solves than a refactorisation."""
        rho = nt / norm
        if not rho < KEEP_SLOW:
            return False
        return np.log(info["tol"] / nt) / np.log(rho) <= self.body.refactor_cost

    def _line_search(self, z, dz, norm, fixed, factor):
        alpha = 0.5
        worst = None
        for _ in range(MAX_BACKTRACKS):
            zt = z + alpha * dz
            rt, info = self.residual(zt, fixed)
            nt = np.inf if info["inverted"] else self.norm(rt)
            if nt <= (1.0 - 1e-4 * alpha) * norm:
                return zt, rt, nt, info
            worst = info if worst is None or info["least_J"][0] < worst["least_J"][0] else worst
            alpha *= 0.5
        raise _Failure("the line search found no admissible descent", worst)

    def _finish(self, info, r):
        b = self.body
        info["tol"] = max(b.rtol * info["scale"], b.atol)
        return r, info


class _Dirichlet(_Problem):
    """Every surface node prescribed.  Unknowns: interior positions and the pressure; at
    nu = 1/2 also a uniform dilatation mu (pressure rows int (J - 1 - mu) q) with the
    gauge mean(p) = given: there the mean pressure is a null mode and (V - V0) a
    compatibility condition of the data, which the bordered pair turns into a
    diagnostic (mu = (V - V0)/V0)."""

    objective = False

    def __init__(self, body):
        b = body
        self.fixed_nodes = np.arange(b.n_surface)
        ni = b.n_nodes - b.n_surface
        self.row_of = np.full((b.n_nodes, 3), -1)
        self.row_of[b.n_surface:] = np.arange(3 * ni).reshape(-1, 3)
        self.col_of = self.row_of
        self.p0 = 3 * ni
        self.incompressible = b.kinv == 0.0
        self.n = self.p0 + b.n_pressure + (1 if self.incompressible else 0)
        self.n_state = self.n
        self.anchor = np.concatenate([np.repeat(np.arange(b.n_surface, b.n_nodes), 3), b.pressure_nodes,
                                      [-1] if self.incompressible else []]).astype(np.int64)
        self.mean_pressure = 0.0
        super().__init__(body)

    def prepare(self, mean_pressure=0.0):
        self.mean_pressure = mean_pressure

    def extra_pattern(self):
        b = self.body
        if not self.incompressible:
            e = np.empty(0, dtype=np.int64)
            return e, e, e
        pidx = self.p0 + np.arange(b.n_pressure)
        mu = np.full(b.n_pressure, self.n - 1)
        return np.concatenate([pidx, mu]), np.concatenate([mu, pidx]), np.full(2 * b.n_pressure, -1)

    def extra_values(self, z, fixed):
        if not self.incompressible:
            return np.empty(0)
        pv = self.body._pressure_volumes
        return np.concatenate([-pv, -pv])

    def reference_state(self):
        b = self.body
        z = np.zeros(self.n)
        z[:self.p0] = b.mesh.nodes[b.n_surface:].reshape(-1)
        return z, b.mesh.nodes[:b.n_surface].reshape(-1).copy()

    def state_of(self, warm):
        if not isinstance(warm, DirichletEquilibrium):
            raise InputError("warm: a DirichletEquilibrium of this body")
        b = self.body
        z = np.zeros(self.n)
        z[:self.p0] = warm.positions[b.n_surface:].reshape(-1)
        z[self.p0:self.p0 + b.n_pressure] = warm.pressure
        if self.incompressible:
            z[-1] = warm.volume_mismatch
        return z, warm.positions[:b.n_surface].reshape(-1).copy()

    def positions(self, z, fixed):
        return np.vstack([fixed.reshape(-1, 3), z[:self.p0].reshape(-1, 3)])

    def residual(self, z, fixed):
        b = self.body
        x = self.positions(z, fixed)
        p = z[self.p0:self.p0 + b.n_pressure]
        f, rp, J = b._internal(x, p)
        r = np.empty(self.n)
        r[:self.p0] = f[b.n_surface:].reshape(-1)
        r[self.p0:self.p0 + b.n_pressure] = rp
        if self.incompressible:
            r[self.p0:self.p0 + b.n_pressure] -= z[-1] * b._pressure_volumes
            r[-1] = -(b._pressure_volumes @ p - b.reference_volume * self.mean_pressure)
        info = dict(inverted=not np.all(J > 0), least_J=b.least_J(J), scale=float(np.linalg.norm(f[:b.n_surface])),
                    reaction=f[:b.n_surface])
        return self._finish(info, r)

    def result(self, z, fixed, info, common):
        b = self.body
        return DirichletEquilibrium(pressure=z[self.p0:self.p0 + b.n_pressure].copy(),
                                    reaction=info["reaction"].copy(),
                                    volume_mismatch=float(z[-1]) if self.incompressible else 0.0, **common)


class _Corner(_Problem):
    """Surface corners prescribed.  Rows: force balance at every node (index 3 n + i), the
    pressure equations and the gauge (last); unknowns at the same indices: the positions
    of the free nodes, the nominal traction T_l at the rows of corner l, the pressures,
    and last lam (nu < 1/2) or mu (nu = 1/2).

    At nu = 1/2 the factorised matrix is that of the relaxed problem: the pressure rows
    read int (J - 1 - mu) q dV0 = 0 (a uniform dilatation mu, the q = 1 row then gives
    mu = (V - V0)/V0) and the gauge removes T's normal mean.  Its conditioning is that of
    the compressible body (smallest singular value 5.0e-3, level 1, against 2.1e-4 for
    the problem without gauge and mu), and it converges from the reference state at
    stretch 1.5 where plain Newton on the exact problem does not (level 2).  The exact
    problem (``relax_volume`` False, the default) is that matrix bordered by one more
    unknown w, the gauge's right-hand side (sum T . h = w, so T keeps a normal mean), and
    one more row, mu = 0: a rank-one correction on the same LU (one extra solve per
    factorisation).  A cold solve converges the relaxed problem first (stage "relaxed"),
    then the exact one from there (stage "exact"); a warm solve goes to "exact" directly."""

    def __init__(self, body):
        b = body
        self.fixed_nodes = np.arange(b.n_corners)
        self.row_of = np.arange(3 * b.n_nodes).reshape(-1, 3)
        self.col_of = self.row_of.copy()
        self.col_of[:b.n_corners] = -1
        self.p0 = 3 * b.n_nodes
        self.with_lam = b.kinv > 0.0
        self.with_mu = not self.with_lam
        self.exact_volume = self.with_mu and not b.relax_volume
        self.objective = b.gauge == "current"
        self.n = self.p0 + b.n_pressure + 1
        self.n_state = self.n + (1 if self.exact_volume else 0)
        self.shift = None  # the volume direction of a shifted solve (3 Nv,), or None
        self._shift_u = None
        self._pending = None
        self.anchor = np.concatenate([np.repeat(np.arange(b.n_nodes), 3), b.pressure_nodes, [-1]]).astype(np.int64)
        self.stage = "main"
        if self.exact_volume:
            self.fallback = ("relaxed", "exact")
        super().__init__(body)

    @property
    def bordered(self):
        """Whether the state has one more unknown and row (the exact body's T normal mean
        w, or a shifted solve's amplitude a; the row mu = 0)."""
        return self.exact_volume or self.shift is not None

    def stages(self, warm):
        if not self.bordered:
            return ("main",)
        return ("relaxed", "exact") if warm is None else ("exact",)

    def prepare(self, volume_direction=None):
        b = self.body
        self._row = None  # the current gauge row (see _current_gauge): one per solve at least
        self.shift = None
        self._shift_u = None
        self._pending = None
        if volume_direction is not None:
            if not (self.with_mu and b.relax_volume):
                raise InputError("volume_direction: only for the volume-free body (nu = 1/2, relax_volume=True)")
            if callable(volume_direction):  # evaluated once, at the volume-free prediction for these corners
                self._pending = volume_direction
                self.shift = np.zeros(3 * b.n_corners)
            else:
                self._take_direction(volume_direction)
        self.n_state = self.n + (1 if self.bordered else 0)

    def _take_direction(self, w):
        w = np.asarray(w, float)
        if w.shape != (self.body.n_corners, 3):
            raise InputError(f"volume direction: shape {w.shape}, need ({self.body.n_corners}, 3)")
        self.shift = w.reshape(-1).copy()
        self._shift_u = None
        self._pending = None

    def _direction_at(self, z, fixed):
        """A callable volume direction, evaluated at the surface of state (z, fixed)."""
        if self._pending is not None and self.stage == "exact":
            self._take_direction(self._pending(self.positions(z, fixed)[:self.body.n_surface]))

    def note(self, z):
        if self.stage != "exact" or not self.exact_volume:
            return ""
        return (f"; the volume-free (relaxed) solution for these corners has (V - V0)/V0 = {z[self.n - 1]:.3g}: "
                "corners an incompressible body may not follow")

    def extra_pattern(self):
        """Entries past the elements' (values in this order from :meth:`extra_values`):
        -M at (surface row, T column); with lam: -g at (surface row, lam), -lam dg/dx at
        (surface row, surface position); with mu: -int q dV0 at (pressure row, mu); the
        gauge row at T and (current gauge) at the surface positions."""
        b = self.body
        el = b._el
        ne = len(el)
        comp = np.arange(3)
        r = np.broadcast_to(3 * el[:, :, None, None] + comp, (ne, 6, 3, 3))  # (Ne, 6 a, 3 l, 3 i)
        c = np.broadcast_to(3 * el[:, None, :3, None] + comp, (ne, 6, 3, 3))
        rows, cols, fcols = [r.ravel()], [c.ravel()], [np.full(r.size, -1)]
        last = self.n - 1
        nodes = (3 * el[:, :, None] + comp).reshape(ne, 18)
        if self.with_lam:
            ns = 3 * b.n_surface
            ra = np.repeat(nodes[:, :, None], 18, axis=2).ravel()  # (Ne, 18 a i, 18 b k)
            cb = np.repeat(nodes[:, None, :], 18, axis=1).ravel()
            rows += [np.arange(ns), ra]
            cols += [np.full(ns, last), self.col_of.ravel()[cb]]
            fcols += [np.full(ns, -1), self.fixed_dof.ravel()[cb]]
        else:
            rows += [self.p0 + np.arange(b.n_pressure)]
            cols += [np.full(b.n_pressure, last)]
            fcols += [np.full(b.n_pressure, -1)]
        nc = 3 * b.n_corners
        rows += [np.full(nc, last)]
        cols += [np.arange(nc)]
        fcols += [np.full(nc, -1)]
        if b.gauge == "current":
            rows += [np.full(nodes.size, last)]
            cols += [self.col_of.ravel()[nodes.ravel()]]
            fcols += [self.fixed_dof.ravel()[nodes.ravel()]]
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(fcols)

    def extra_values(self, z, fixed):
        b = self.body
        x, T, _, lam = self._unpack(z, fixed)
        vals = [-np.repeat(b._mpsi[:, :, :, None], 3, axis=3).ravel()]  # diagonal in the components
        xs_el = x[b._el]
        t0, t1, a = b._area_vectors(xs_el)
        # d(t0 x t1) = -[t1]_x dt0 + [t0]_x dt1, with dt0 = dxi_b dx_b, dt1 = deta_b dx_b
        D = (-np.einsum("qb,eqik->eqibk", b._dxi, _cross_matrices(t1))
             + np.einsum("qb,eqik->eqibk", b._deta, _cross_matrices(t0)))
        if self.with_lam:
            dg = np.einsum("qa,eqibk->eaibk", b._wpsi, D)
            vals += [-b._pressure_load(a).ravel(), -lam * dg.ravel()]
        else:
            vals += [-b._pressure_volumes]
        if b.gauge == "current":
            dh = np.einsum("ql,eqibk->elibk", b._wphi, D)
            vals += [b._corner_vectors(xs_el, a).ravel(), np.einsum("eli,elibk->ebk", T[b._el[:, :3]], dh).ravel()]
        else:
            vals += [b._n0.ravel()]
        return np.concatenate(vals)

    # ------------------------------------------------------------ the gauge row, kept current
    def factorise(self, z, fixed):
        factor = super().factorise(z, fixed)
        if self.body.gauge == "current":
            factor.gauge_row = self._gauge_row(z, fixed)
            factor.gauge_inverse = None  # A_f^-1 e_gauge, once asked for
        return factor

    def linearise_at(self, z, fixed):
        # the gauge row is taken at the first chord step of each factorisation and frame: it
        # moves less over one call's iterates than their own corrections
        self._row_state = (z, fixed) if self.body.gauge == "current" else None

    def _gauge_row(self, z, fixed):
        """The gauge row's derivative (n,) at a state: h_l at T_l, sum_l T_l . dh_l/dx at
        the free surface positions (the entries of extra_values, summed)."""
        b = self.body
        x, T, _, _ = self._unpack(z, fixed)
        xs_el = x[b._el]
        t0, t1, a = b._area_vectors(xs_el)
        Tw = np.einsum("ql,eli->eqi", b._wphi, T[b._el[:, :3]])  # sum_l w_q phi_l T_l (Ne, Q, 3)
        # T . d(t0 x t1) = (t1 x T) . dt0 + (T x t0) . dt1, dt0 = dxi_b dx_b, dt1 = deta_b dx_b
        vals = (np.einsum("qb,eqk->ebk", b._dxi, np.cross(t1, Tw))
                + np.einsum("qb,eqk->ebk", b._deta, np.cross(Tw, t0)))
        cols = self.col_of[b._el].reshape(-1)
        ok = cols >= 0
        row = np.bincount(cols[ok], vals.reshape(-1)[ok], minlength=self.n)
        row[:3 * b.n_corners] += b._corner_vectors(xs_el, a).ravel()
        return row

    def _current_gauge(self, factor, R, y):
        """A^-1 rhs from y = (Q A_f Q^T)^-1 rhs for A the kept tangent with its gauge row
        replaced by the current one (Sherman-Morrison: the row is bilinear in T and x, and
        the stale row dominates the chord steps' residual otherwise)."""
        if getattr(self, "_row_state", None) is None or getattr(factor, "gauge_row", None) is None:
            return y
        if self._row is None or self._row[0] is not factor or self._row[1] is not R:
            self._row = (factor, R, self._gauge_row(*self._row_state) - self._rotate(factor.gauge_row, R))
        if factor.gauge_inverse is None:
            e = np.zeros(self.n)
            e[self.n - 1] = 1.0
            factor.gauge_inverse = factor.solve(e, refine=True)
        v = self._rotate(factor.gauge_inverse, R)
        d = self._row[2]
        return y - np.multiply.outer(v, (d @ y) / (1.0 + d @ v))

    def _gauge_vectors(self, x, a=None):
        b = self.body
        if b.gauge != "current":
            return b._n0
        return b._corner_vectors(x[b._el], a)

    def reference_state(self):
        b = self.body
        z = np.zeros(self.n_state)
        z[:self.p0] = b.mesh.nodes.reshape(-1)
        z[:3 * b.n_corners] = 0.0
        return z, b.mesh.nodes[:b.n_corners].reshape(-1).copy()

    def state_of(self, warm):
        if not isinstance(warm, CornerEquilibrium):
            raise InputError("warm: a CornerEquilibrium of this body")
        b = self.body
        z = np.zeros(self.n_state)
        z[:self.p0] = warm.positions.reshape(-1)
        z[:3 * b.n_corners] = warm.nominal_traction.reshape(-1)
        z[self.p0:self.p0 + b.n_pressure] = warm.pressure
        z[self.n - 1] = warm.uniform_pressure if self.with_lam else warm.volume_mismatch
        if self.exact_volume:  # the gauge's right-hand side: T's normal mean, as the state has it
            z[self.n] = np.sum(warm.nominal_traction * self._gauge_vectors(warm.positions))
        return z, warm.positions[:b.n_corners].reshape(-1).copy()

    def moved(self, z, R, c0, c1):
        """A state rigidly moved: x -> R (x - c0) + c1, T -> R T (the scalars unchanged)."""
        b = self.body
        out = z.copy()
        v = z[:self.p0].reshape(-1, 3)
        w = out[:self.p0].reshape(-1, 3)
        nc = b.n_corners
        w[nc:] = (v[nc:] - c0) @ R.T + c1
        w[:nc] = v[:nc] @ R.T
        return out

    def positions(self, z, fixed):
        x = z[:self.p0].reshape(-1, 3).copy()
        x[:self.body.n_corners] = fixed.reshape(-1, 3)
        if self.shift is not None:
            x[:self.body.n_corners] += z[self.n] * self.shift.reshape(-1, 3)
        return x

    def _unpack(self, z, fixed):
        b = self.body
        return (self.positions(z, fixed), z[:3 * b.n_corners].reshape(-1, 3), z[self.p0:self.p0 + b.n_pressure],
                z[self.n - 1] if self.with_lam else 0.0)

    def residual(self, z, fixed):
        b = self.body
        self._direction_at(z, fixed)  # a callable direction not yet taken (no prediction came first)
        x, T, p, lam = self._unpack(z, fixed)
        f, rp, J = b._internal(x, p)
        scale = float(np.linalg.norm(f[:b.n_surface]))
        f[:b.n_surface] -= b.nodal_load(T)
        a = b._area_vectors(x[b._el])[2]
        if self.with_lam:
            f[:b.n_surface] -= lam * b._pressure_load(a)
        else:
            rp -= z[self.n - 1] * b._pressure_volumes
        r = np.empty(self.n_state)
        r[:self.p0] = f.reshape(-1)
        r[self.p0:self.p0 + b.n_pressure] = rp
        r[self.n - 1] = np.sum(T * self._gauge_vectors(x, a))
        if self.exact_volume:
            r[self.n - 1] -= z[self.n]
        if self.bordered:
            # mu = 0, as a volume residual (weighted like the pressure rows by G in the norm)
            r[self.n] = b.shear_modulus * b.reference_volume * z[self.n - 1] if self.stage == "exact" else 0.0
        info = dict(inverted=not np.all(J > 0), least_J=b.least_J(J), scale=scale)
        return self._finish(info, r)

    # ------------------------------------------------------------ the bordered exact problem
    def _border(self, factor, R):
        """u = A^-1 c on ``factor``, in the current frame: c = d r / d w = -e_gauge (the
        exact body), or c = d r / d a = B w (a shifted solve: the prescribed columns'
        response to the corners' shift, -Z w where the dense corner tangent is kept)."""
        if self.shift is not None:
            if self._shift_u is None or self._shift_u[0] is not factor or self._shift_u[1] is not R:
                self._shift_u = (factor, R, -super()._predict(factor, R, self.shift))
            return self._shift_u[2]
        if getattr(factor, "u", None) is None:
            c = np.zeros(self.n)
            c[self.n - 1] = -1.0
            factor.u = factor.solve(c, refine=True)  # the dense corner tangent is bordered with it
        return self._rotate(factor.u, R)

    def _bordered(self, factor, R, y0, rho_mu):
        """[y; w] solving [[A, c], [d^T, 0]] [y; w] = [rho; rho_mu] from y0 = A^-1 rho
        (d = G V0 e_mu)."""
        u = self._border(factor, R)
        d = self.body.shear_modulus * self.body.reference_volume
        w = (d * y0[self.n - 1] - rho_mu) / (d * u[self.n - 1])
        y = y0 - np.multiply.outer(u, w)
        return np.concatenate([y, np.atleast_1d(w)[None] if y.ndim == 2 else np.atleast_1d(w)])

    def _solve(self, factor, R, rhs):
        if not self.bordered:
            return self._current_gauge(factor, R, super()._solve(factor, R, rhs))
        y0 = self._current_gauge(factor, R, super()._solve(factor, R, rhs[:self.n]))
        if self.stage == "relaxed":
            return np.concatenate([y0, [0.0]])
        return self._bordered(factor, R, y0, rhs[self.n])

    def _predict(self, factor, R, dfix, z=None, fixed=None):
        if not self.bordered:
            return super()._predict(factor, R, dfix)  # -A^-1 B dfix
        if self.stage == "relaxed":
            return np.concatenate([super()._predict(factor, R, dfix), [0.0]])
        if z is not None:  # a callable direction: at the start state with the target corners
            self._direction_at(z, fixed)
        if self.shift is not None:  # the shift's column -A^-1 B w beside the prediction's: one solve
            both = super()._predict(factor, R, np.column_stack([dfix, self.shift]))
            dz = both[:, 0]
            self._shift_u = (factor, R, -both[:, 1])
        else:
            dz = super()._predict(factor, R, dfix)
        # the exact body keeps its mu (0); a shifted solve takes it to 0 to first order
        rho = 0.0 if self.exact_volume or z is None else -self.body.shear_modulus * self.body.reference_volume * z[self.n - 1]
        return self._bordered(factor, R, dz, rho)

    def result(self, z, fixed, info, common):
        b = self.body
        x, T, p, lam = self._unpack(z, fixed)
        return CornerEquilibrium(pressure=p.copy(), surface_positions=x[:b.n_surface].copy(),
                                 nominal_traction=T.copy(), uniform_pressure=float(lam),
                                 volume_mismatch=0.0 if self.with_lam else float(z[self.n - 1]),
                                 volume_shift=float(z[self.n]) if self.shift is not None else 0.0, **common)

    def tangent(self, eq, fresh=True):
        b = self.body
        self.prepare()
        z, fixed = self.state_of(eq)
        R = None
        if fresh or self.factor is None:
            self.factor = self.factorise(z, fixed)
        else:
            R = self.rotation(self.factor, fixed)
        f = self.factor
        if f.Z is None:
            f.Z = -f.solve(f.B.toarray(), refine=True)
        nc3 = 3 * b.n_corners
        Z = f.Z if R is None else self._rotate(f.Z, R) @ np.kron(np.eye(b.n_corners), R).T
        if self.exact_volume:
            self.stage = "exact"
            Z = self._bordered(f, R, Z, np.zeros(nc3))
        dT = Z[:nc3].copy()
        dxs = Z[:3 * b.n_surface].copy()
        dxs[:nc3] = np.eye(nc3)
        dlam = Z[self.n - 1].copy() if self.with_lam else np.zeros(nc3)
        return dT, dxs, dlam
