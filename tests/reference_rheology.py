"""Independent analytic reference: stresslet and Jeffery-orbit rheology of a rigid spheroid.

Pure numpy/scipy; imports nothing from ``bemsweep``.  Run ``python tests/reference_rheology.py``
for the self-checks (``_self_check``).  Not a test module (no ``test_`` names).

Problem and conventions
-----------------------
Rigid, force- and torque-free spheroid in unbounded simple shear ``u = gd * z e_x``
(flow x, gradient z, vorticity y), ``mu = 1``, ``gd = 1`` unless given.  Aspect ratio
``r = minor/major`` in (0, 1].  Semi-axes scaled to the volume of the unit sphere,
``V = 4 pi / 3`` (equal-volume radius a = 1):

    prolate: symmetry semi-axis a_s = r**(-2/3), equatorial a_e = r**(1/3)
    oblate:  symmetry semi-axis a_s = r**(2/3),  equatorial a_e = r**(-1/3)

``p = (cos th, 0, sin th)`` is the unit symmetry axis, ``th`` measured from +x toward +z.
``re = a_s / a_e`` (prolate 1/r > 1, oblate r < 1, sphere 1).

Ambient flow: velocity gradient ``L_ij = du_i/dx_j``, ``L_xz = gd``; strain rate
``E = gd/2 (e_x e_z + e_z e_x)``; vorticity ``curl u = gd e_y``, so the fluid's angular
velocity is ``Omega = (gd/2) e_y``: rotation about +y turns +z toward +x.

Jeffery (1922), free rotation:
    omega = Omega + B p x (E.p),    B = (re**2 - 1) / (re**2 + 1)
(equivalently, in the body's principal frame, with rate tensors W_ij = (du_i/dx_j - du_j/dx_i)/2
and omega_ij likewise, omega_ij = W_ij - (a_i**2 - a_j**2)/(a_i**2 + a_j**2) E_ij; both are checked).
In the x-z plane ``dp/dt = omega x p`` gives

    d th / dt = -gd (cos**2 th + re**2 sin**2 th) / (re**2 + 1)   < 0 always,

i.e. th DECREASES (tumbling clockwise seen from +y, the sense of the fluid's rotation).
From th(0) = 0:  tan th = -(1/re) tan(gd t / (re + 1/re)),  full period
T = 2 pi (re + 1/re) / gd (th goes through -2 pi); the stresslet is pi-periodic, so it
repeats every T/2.

Stresslet (route A, Kim & Karrila 1991, "Microhydrodynamics", ch. 3, section 3.3 and the
spheroid resistance-function tables (prolate spheroid; the table/equation numbers were not
checked against the book).  With the KK prolate notation: ``a`` = semi-axis along the
symmetry axis d = p, eccentricity e, e**2 = 1 - (a_e/a_s)**2, L = ln((1+e)/(1-e)):

    X^M = (8/15) e^5 / [(3 - e^2) L - 6 e]
    Y^M = (4/5) e^5 [2e(1 - 2e^2) - (1 - e^2) L] / {[2e(2e^2 - 3) + 3(1 - e^2) L][-2e + (1 + e^2) L]}
    Z^M = (16/5) e^5 (1 - e^2) / [3 (1 - e^2)^2 L - 2e(3 - 5e^2)]
    Y^C = (4/3) e^3 (2 - e^2) / [-2e + (1 + e^2) L]
    Y^H = (4/3) e^5 / [-2e + (1 + e^2) L]

all -> 1 as e -> 0 (sphere) except Y^H -> 0.  (X^A..Y^H as above also appear in public
Stokesian-dynamics code, e.g. floripy's prolate/oblate force-torque scripts, which confirms
the Y^C, Y^H forms; the X^M, Y^M, Z^M forms are checked here against route B.)
The stresslet is

    S = (20/3) pi mu a^3 [X^M d0 + Y^M d1 + Z^M d2] : E
        + 8 pi mu a^3 Y^H sym( (d x (omega - Omega)) d )

with the KK projectors (on symmetric traceless tensors; d0 + d1 + d2 = identity there)
    d0_ijkl = 3/2 (d_i d_j - delta_ij/3)(d_k d_l - delta_kl/3)
    d1_ijkl = 1/2 (d_i delta_jl d_k + d_j delta_il d_k + d_i delta_jk d_l + d_j delta_ik d_l - 4 d_i d_j d_k d_l)
    d2_ijkl = 1/2 (delta_ik delta_jl + delta_jk delta_il - delta_ij delta_kl + d_i d_j delta_kl + delta_ij d_k d_l
                   - d_i delta_jl d_k - d_j delta_il d_k - d_i delta_jk d_l - d_j delta_ik d_l + d_i d_j d_k d_l).
The rotation term is the transpose (Lorentz reciprocity, symmetric grand resistance
matrix) of the strain-to-torque coupling T = 8 pi mu a^3 [Y^C (Omega - omega)_perp - Y^H (E.d) x d];
with it, T = 0 gives exactly Jeffery's B = Y^H / Y^C = e^2/(2 - e^2) (checked).  For the
only rotation-coupled mode (d1) the torque-free coefficient is
(20/3) pi a^3 [Y^M - (3/5) (Y^H)^2 / Y^C].
Oblate: every function above is an even function of e (a function of s = e^2), and so is
a^3 times it; the oblate spheroid is the continuation to s = 1 - (a_e/a_s)^2 < 0 with
a = a_s (the short semi-axis), L/(2e) = atanh(e)/e -> atan(t)/t, t = sqrt(-s).  This is
the same as KK's oblate table written with the equatorial radius (checked for Y^C, Y^H
against those closed forms).  Near s = 0 the brackets are evaluated from their power
series (the leading terms cancel exactly).

Route B (independent check, general ellipsoid): a rigid torque-free ellipsoid is the
infinitely stiff limit of Eshelby's (1957) equivalent inclusion in an incompressible
(nu = 1/2) matrix, Stokes flow being incompressible elasticity.  Interior strain rate
E + Sesh : eps* = 0, so the stresslet is S = -2 mu V eps* = 2 mu V Sesh^{-1} : E on
symmetric traceless tensors, with (Mura 1987, ch. 2 sec. 11, nu = 1/2, principal frame)
    Sesh_iiii = (3/2) a1a2a3 a_i^2 I_ii,  Sesh_iijj = (1/2) a1a2a3 a_j^2 I_ij,
    Sesh_ijij = (1/4) a1a2a3 (a_i^2 + a_j^2) I_ij,
    I_ij = int_0^inf dl / [(a_i^2 + l)(a_j^2 + l) Delta],  Delta^2 = prod_k (a_k^2 + l)
(the integrals of Jeffery 1922, done by quadrature).  E.g. off-diagonal
S_12 = (16 pi mu / 3) E_12 / [(a1^2 + a2^2) I_12].  The symmetric eigenstrain carries no
torque, so this is the torque-free (Jeffery-rotating) particle.

In terms of the Leal & Hinch / Hinch & Leal (1971, 1972) shape functions A, B, C
(S = 2 mu V [A pp(pp:E) + B(pp.E + E.pp) + C E], traceless part):
C = l2, B = l1 - l2, A = 3/2 l0 - 2 l1 + 1/2 l2 with l_m the torque-free eigenvalue of mode
d_m divided by 2 mu V.  On the in-plane orbit (gd = mu = 1):
    [eta] = S_xz/V = 2A cos^2 sin^2 + B + C,   N1 = (S_xx - S_zz)/V = (A/2) sin 4th,
    N2 = (S_zz - S_yy)/V = 2 cos sin (A sin^2 + B).
N1 and N2 are odd in th and dt/dth is even, so their period averages vanish; the
average of [eta] is B + C + A re/(re + 1)^2 (closed form, used as a check of the quadrature).

Other checks in ``_self_check``: sphere (Einstein 5/2, N1 = N2 = 0), the isotropic
orientation average against Simha's (1940) spheroid formula without its Brownian term
(the Jeffery-integral form quoted in Wikipedia's "Intrinsic viscosity" article), and the
slender-body limits A ~ re^2 / (2 (ln 2re - 1.5)), C -> 2 (Hinch & Leal 1972; recalled,
checked loosely).
"""

import numpy as np
from scipy.integrate import quad

VOLUME = 4.0 * np.pi / 3.0
_EPS3 = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS3[_i, _j, _k], _EPS3[_j, _i, _k] = 1.0, -1.0


# ----------------------------------------------------------------------------- geometry
def semi_axes(shape, r):
    """(a_s, a_e): symmetry and equatorial semi-axes of the equal-volume spheroid."""
    r = float(r)
    if not 0.0 < r <= 1.0:
        raise ValueError(f"aspect ratio {r}: must be in (0, 1]")
    if shape == "sphere" or r == 1.0:
        return 1.0, 1.0
    if shape == "prolate":
        return r ** (-2.0 / 3.0), r ** (1.0 / 3.0)
    if shape == "oblate":
        return r ** (2.0 / 3.0), r ** (-1.0 / 3.0)
    raise ValueError(f"shape {shape!r}")


def axis_ratio(shape, r):
    """re = a_s / a_e (> 1 prolate, < 1 oblate)."""
    a_s, a_e = semi_axes(shape, r)
    return a_s / a_e


def director(theta):
    return np.array([np.cos(theta), 0.0, np.sin(theta)])


def rotation(theta):
    """Body frame (axis 1 = symmetry axis) to lab: e1 -> p(theta), e2 -> e_y."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def shear(gd=1.0):
    """(E, Omega vector, W) of u = gd z e_x."""
    Lg = np.zeros((3, 3))
    Lg[0, 2] = gd
    E = 0.5 * (Lg + Lg.T)
    W = 0.5 * (Lg - Lg.T)
    return E, _axial(W), W


def _axial(W):
    """Vector w with W_ij = -eps_ijk w_k (so W.x = w x x)."""
    return -0.5 * np.einsum("ijk,ij->k", _EPS3, W)


def jeffery_B(shape, r):
    re = axis_ratio(shape, r)
    return (re * re - 1.0) / (re * re + 1.0)


def jeffery_omega(shape, r, theta, gd=1.0):
    """omega = Omega + B p x (E.p)."""
    E, Om, _ = shear(gd)
    p = director(theta)
    return Om + jeffery_B(shape, r) * np.cross(p, E @ p)


# ------------------------------------------------------------------- KK functions (route A)
_NSER = 80
_G = 1.0 / (2.0 * np.arange(_NSER) + 1.0)  # atanh(e)/e = sum s^n / (2n + 1)


def _g(s):
    """atanh(e)/e with s = e^2 (continued to s < 0 as atan(t)/t, t^2 = -s)."""
    if s > 0:
        e = np.sqrt(s)
        return np.arctanh(e) / e
    if s < 0:
        t = np.sqrt(-s)
        return np.arctan(t) / t
    return 1.0


def _bracket(P, Q, k, s):
    """(P(s) g(s) + Q(s)) / s^k; P, Q coefficient lists (ascending); the first k series
    coefficients vanish analytically."""
    if abs(s) < 0.3:
        c = np.convolve(P, _G)[:_NSER]
        c[: len(Q)] += Q
        assert np.all(np.abs(c[:k]) < 1e-12), c[:k]
        return np.polynomial.polynomial.polyval(s, c[k:])
    pv = np.polynomial.polynomial.polyval
    return (pv(s, P) * _g(s) + pv(s, Q)) / s**k


def kk_functions(shape, r):
    """dict with a (= a_s, the KK length), s = e^2, XM, YM, ZM, XC, YC, YH."""
    a_s, a_e = semi_axes(shape, r)
    s = 1.0 - (a_e / a_s) ** 2
    dX = _bracket([6.0, -2.0], [-6.0], 2, s)             # [(3-e2)L - 6e] / e^5
    nY = _bracket([-2.0, 2.0], [2.0, -4.0], 1, s)         # [2e(1-2e2) - (1-e2)L] / e^3
    dY1 = _bracket([6.0, -6.0], [-6.0, 4.0], 2, s)        # [2e(2e2-3) + 3(1-e2)L] / e^5
    dY2 = _bracket([2.0, 2.0], [-2.0], 1, s)              # [-2e + (1+e2)L] / e^3
    dZ = _bracket([6.0, -12.0, 6.0], [-6.0, 10.0], 2, s)  # [3(1-e2)^2 L - 2e(3-5e2)] / e^5
    dXC = _bracket([-2.0, 2.0], [2.0], 1, s)              # [2e - (1-e2)L] / e^3
    return dict(a=a_s, s=s,
                XM=(8.0 / 15.0) / dX,
                YM=0.8 * nY / (dY1 * dY2),
                ZM=3.2 * (1.0 - s) / dZ,
                XC=(4.0 / 3.0) * (1.0 - s) / dXC,
                YC=(4.0 / 3.0) * (2.0 - s) / dY2,
                YH=(4.0 / 3.0) * s / dY2)


def kk_projectors(d):
    """KK's d0, d1, d2 (3x3x3x3) for unit axis d."""
    d = np.asarray(d, float)
    I = np.eye(3)
    dd = np.outer(d, d)
    A = dd - I / 3.0
    d0 = 1.5 * np.einsum("ij,kl->ijkl", A, A)
    t = np.einsum("i,jl,k->ijkl", d, I, d)  # d_i delta_jl d_k
    mixed = t + t.transpose(1, 0, 2, 3) + t.transpose(0, 1, 3, 2) + t.transpose(1, 0, 3, 2)
    dddd = np.einsum("i,j,k,l->ijkl", d, d, d, d)
    d1 = 0.5 * (mixed - 4.0 * dddd)
    iso = np.einsum("ik,jl->ijkl", I, I) + np.einsum("jk,il->ijkl", I, I)
    d2 = 0.5 * (iso - np.einsum("ij,kl->ijkl", I, I) + np.einsum("ij,kl->ijkl", dd, I)
                + np.einsum("ij,kl->ijkl", I, dd) - mixed + dddd)
    return d0, d1, d2


def stresslet(shape, r, theta, gd=1.0, mu=1.0):
    """Torque-free rigid stresslet (3x3, lab frame, units mu gd a^3) by route A (KK)."""
    f = kk_functions(shape, r)
    a3 = f["a"] ** 3
    E, Om, _ = shear(gd)
    d = director(theta)
    d0, d1, d2 = kk_projectors(d)
    M = f["XM"] * d0 + f["YM"] * d1 + f["ZM"] * d2
    S = (20.0 / 3.0) * np.pi * a3 * np.einsum("ijkl,kl->ij", M, E)
    w = jeffery_omega(shape, r, theta, gd) - Om
    h = np.outer(np.cross(d, w), d)
    S += 8.0 * np.pi * a3 * f["YH"] * 0.5 * (h + h.T)
    return mu * S


def mode_eigenvalues(shape, r):
    """Torque-free eigenvalues (l0, l1, l2) of S / (2 mu V) on modes d0, d1, d2 (route A)."""
    f = kk_functions(shape, r)
    c = (20.0 / 3.0) * np.pi * f["a"] ** 3 / (2.0 * VOLUME)
    return (c * f["XM"], c * (f["YM"] - 0.6 * f["YH"] ** 2 / f["YC"]), c * f["ZM"])


def shape_functions(shape, r):
    """Leal-Hinch (A, B, C) from the mode eigenvalues."""
    l0, l1, l2 = mode_eigenvalues(shape, r)
    return 1.5 * l0 - 2.0 * l1 + 0.5 * l2, l1 - l2, l2


# -------------------------------------------------------------- Eshelby ellipsoid (route B)
def _I(a2, i, j):
    f = lambda l: 1.0 / ((a2[i] + l) * (a2[j] + l) * np.sqrt(np.prod(a2 + l)))
    return quad(f, 0.0, np.inf, epsabs=0.0, epsrel=1e-13, limit=400)[0]


def eshelby_tensor(axes):
    """Incompressible (nu = 1/2) Eshelby tensor of an ellipsoid, principal frame."""
    a = np.asarray(axes, float)
    a2, abc = a * a, np.prod(a)
    S = np.zeros((3, 3, 3, 3))
    for i in range(3):
        S[i, i, i, i] = 1.5 * abc * a2[i] * _I(a2, i, i)
        for j in range(3):
            if j != i:
                Iij = _I(a2, i, j)
                S[i, i, j, j] = 0.5 * abc * a2[j] * Iij
                v = 0.25 * abc * (a2[i] + a2[j]) * Iij
                S[i, j, i, j] = S[i, j, j, i] = v
    return S


def _traceless_basis():
    B = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        b = np.zeros((3, 3))
        b[i, j] = b[j, i] = 1.0 / np.sqrt(2.0)
        B.append(b)
    B.append(np.diag([1.0, -1.0, 0.0]) / np.sqrt(2.0))
    B.append(np.diag([1.0, 1.0, -2.0]) / np.sqrt(6.0))
    return np.array(B)


def stresslet_eshelby(axes, R, E, mu=1.0):
    """Torque-free rigid ellipsoid stresslet, semi-axes ``axes`` (principal frame), body
    rotated by R (lab = R body), lab strain rate E."""
    Sesh = eshelby_tensor(axes)
    Eb = R.T @ E @ R
    B = _traceless_basis()
    M = np.einsum("aij,ijkl,bkl->ab", B, Sesh, B)
    eps = np.einsum("a,aij->ij", np.linalg.solve(M, -np.einsum("aij,ij->a", B, Eb)), B)
    V = 4.0 * np.pi / 3.0 * np.prod(axes)
    return R @ (-2.0 * mu * V * eps) @ R.T


def jeffery_omega_body(axes, R, gd=1.0):
    """Jeffery's rate omega_ij = W_ij - (a_i^2 - a_j^2)/(a_i^2 + a_j^2) E_ij, principal frame
    (W_ij = (du_i/dx_j - du_j/dx_i)/2; a long axis along x at rest in the flow turns slower
    than the fluid)."""
    E, _, W = shear(gd)
    Eb, Wb = R.T @ E @ R, R.T @ W @ R
    a2 = np.asarray(axes, float) ** 2
    w = Wb - (a2[:, None] - a2[None, :]) / (a2[:, None] + a2[None, :]) * Eb
    return R @ _axial(w)


# ----------------------------------------------------------------------------- dynamics
def jeffery_rate(shape, r, theta, gd=1.0):
    """d theta / dt on the in-plane orbit (negative)."""
    re = axis_ratio(shape, r)
    return -gd * (np.cos(theta) ** 2 + re * re * np.sin(theta) ** 2) / (re * re + 1.0)


def jeffery_period(shape, r, gd=1.0):
    """Full Jeffery period 2 pi (re + 1/re) / gd (theta advances by -2 pi)."""
    re = axis_ratio(shape, r)
    return 2.0 * np.pi * (re + 1.0 / re) / gd


def jeffery_theta(shape, r, t, gd=1.0):
    """theta(t) from theta(0) = 0, continuous (unwrapped), decreasing."""
    re = axis_ratio(shape, r)
    phi = gd * np.asarray(t, float) / (re + 1.0 / re)
    c, s = np.cos(phi), np.sin(phi)
    return -(phi + np.arctan2((1.0 - re) * s * c, re * c * c + s * s))


# ---------------------------------------------------------------------------- rheology
def rheology(shape, r, theta):
    """Instantaneous ([eta], N1, N2) = (S_xz, S_xx - S_zz, S_zz - S_yy) / (mu gd V)."""
    S = stresslet(shape, r, theta)
    return S[0, 2] / VOLUME, (S[0, 0] - S[2, 2]) / VOLUME, (S[2, 2] - S[1, 1]) / VOLUME


def period_average(shape, r):
    """Time averages over one Jeffery period of [eta], N1, N2 (dict), by quadrature in theta
    with weight |dt/dtheta| (over half a turn, the stresslet being pi-periodic)."""
    half = 0.5 * jeffery_period(shape, r)
    out = {}
    for k, name in enumerate(("eta", "N1", "N2")):
        f = lambda th: rheology(shape, r, th)[k] / abs(jeffery_rate(shape, r, th))
        val = sum(quad(f, lo, hi, epsabs=1e-14, epsrel=1e-12, limit=400)[0]
                  for lo, hi in ((-0.5 * np.pi, 0.0), (0.0, 0.5 * np.pi)))
        out[name] = val / half
    return out


def period_average_closed(shape, r):
    """<[eta]> = B + C + A re/(re+1)^2, <N1> = <N2> = 0 (closed form, for checking)."""
    A, B, C = shape_functions(shape, r)
    re = axis_ratio(shape, r)
    return dict(eta=B + C + A * re / (re + 1.0) ** 2, N1=0.0, N2=0.0)


# -------------------------------------------------------------------------- self-check
def _simha_nonbrownian(a, b):
    """Simha's (4/15)(J + K - L) + (2/3) L + (1/3) M, a = axial, b = equatorial semi-axis."""
    def jint(pb, pa, x_power=0):
        f = lambda x: x**x_power / ((x + b * b) ** pb * (x + a * a) ** pa)
        return quad(f, 0.0, np.inf, epsabs=0.0, epsrel=1e-13, limit=400)[0]
    Ja1, Jb1 = jint(3, 0.5), jint(2, 1.5)
    Ja2, Jb2 = jint(3, 0.5, 1), jint(2, 1.5, 1)
    M = 1.0 / (a * b**4 * Ja1)
    K = M / 2.0
    J = K * Ja2 / Jb2
    L = 2.0 / (a * b * b * (a * a + b * b) * Jb1)
    return (4.0 / 15.0) * (J + K - L) + (2.0 / 3.0) * L + M / 3.0


def _self_check(verbose=True):
    log = print if verbose else (lambda *a: None)
    rng = np.random.default_rng(1)
    cases = [("prolate", 0.4), ("prolate", 0.5), ("prolate", 0.7), ("prolate", 0.9),
             ("prolate", 0.999), ("oblate", 0.5), ("oblate", 0.2), ("oblate", 0.95)]

    # projectors: idempotent, orthogonal, complete on symmetric traceless tensors
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    P = kk_projectors(d)
    B5 = _traceless_basis()
    mats = [np.einsum("aij,ijkl,bkl->ab", B5, p, B5) for p in P]
    for m in range(3):
        for n in range(3):
            assert np.allclose(mats[m] @ mats[n], mats[m] * (m == n), atol=1e-14)
    assert np.allclose(sum(mats), np.eye(5), atol=1e-14)

    # sphere: Einstein, no normal stress differences, omega = Omega
    for th in np.deg2rad([0.0, 17.0, 45.0, 90.0, 133.0]):
        S = stresslet("sphere", 1.0, th)
        assert np.allclose(S, 10.0 * np.pi / 3.0 * shear()[0] * 2.0, atol=1e-13)
        eta, n1, n2 = rheology("sphere", 1.0, th)
        assert abs(eta - 2.5) < 1e-13 and abs(n1) < 1e-13 and abs(n2) < 1e-13
    log("sphere: S_xz/V = 2.5, N1 = N2 = 0 at all theta            ok")

    # near-sphere series branch continuous with r = 1 and with the closed form
    for sh in ("prolate", "oblate"):
        f1 = kk_functions(sh, 1.0 - 1e-9)
        assert all(abs(f1[k] - 1.0) < 1e-8 for k in ("XM", "YM", "ZM", "XC", "YC"))
        lo, hi = (np.sqrt(1 - 0.2999999), np.sqrt(1 - 0.3000001)) if sh == "prolate" else \
                 (1 / np.sqrt(1.2999999), 1 / np.sqrt(1.3000001))
        fa, fb = kk_functions(sh, lo), kk_functions(sh, hi)
        assert all(abs(fa[k] / fb[k] - 1.0) < 1e-6 for k in ("XM", "YM", "ZM", "XC", "YC", "YH"))

    # torque-free consistency: Jeffery's B = Y^H / Y^C exactly
    for sh, r in cases:
        f = kk_functions(sh, r)
        assert abs(f["YH"] / f["YC"] - jeffery_B(sh, r)) < 1e-12
    log("Y^H / Y^C = Jeffery B = (re^2-1)/(re^2+1)                  ok")

    # oblate continuation vs KK's explicit oblate Y^C, Y^H (equatorial radius, e_o)
    for r in (0.2, 0.5, 0.95):
        f = kk_functions("oblate", r)
        a_s, a_e = semi_axes("oblate", r)
        e = np.sqrt(1.0 - r * r)
        q = np.sqrt(1.0 - e * e)
        C = np.arctan(e / q)
        YC = (2.0 / 3.0) * e**3 * (2 - e * e) / (e * q - (1 - 2 * e * e) * C)
        YH = -(2.0 / 3.0) * e**5 / (e * q - (1 - 2 * e * e) * C)
        assert abs(a_s**3 * f["YC"] / (a_e**3 * YC) - 1) < 1e-12
        assert abs(a_s**3 * f["YH"] / (a_e**3 * YH) - 1) < 1e-12
    log("oblate continuation = KK oblate Y^C, Y^H                   ok")

    # route A (KK) vs route B (Eshelby), and the two forms of Jeffery's omega
    worst = 0.0
    for sh, r in cases:
        a_s, a_e = semi_axes(sh, r)
        for th in np.deg2rad([0.0, 30.0, 45.0, 90.0, -61.0]):
            R = rotation(th)
            assert np.allclose(R[:, 0], director(th))
            SA = stresslet(sh, r, th)
            SB = stresslet_eshelby((a_s, a_e, a_e), R, shear()[0])
            assert np.allclose(SA, SA.T, atol=1e-13) and abs(np.trace(SA)) < 1e-12
            worst = max(worst, np.max(np.abs(SA - SB)) / np.max(np.abs(SB)))
            assert np.allclose(jeffery_omega(sh, r, th), jeffery_omega_body((a_s, a_e, a_e), R), atol=1e-14)
    assert worst < 1e-9, worst
    log(f"KK stresslet vs Eshelby ellipsoid: max rel diff {worst:.1e}    ok")

    # orbit: theta(t) solves the ODE, decreases, period
    for sh, r in (("prolate", 0.5), ("oblate", 0.5), ("prolate", 0.1)):
        T = jeffery_period(sh, r)
        t = np.linspace(0.0, T, 2001)
        th = jeffery_theta(sh, r, t)
        h = 1e-6
        num = (jeffery_theta(sh, r, t + h) - jeffery_theta(sh, r, t - h)) / (2 * h)
        assert np.allclose(num, jeffery_rate(sh, r, th), atol=1e-7)
        assert np.all(np.diff(th) < 0) and abs(th[-1] + 2 * np.pi) < 1e-12
        assert abs(jeffery_theta(sh, r, T / 2) + np.pi) < 1e-12
        # dp/dt = omega x p reproduces d theta/dt
        p = director(th[137])
        dp = np.cross(jeffery_omega(sh, r, th[137]), p)
        assert abs(p[0] * dp[2] - p[2] * dp[0] - jeffery_rate(sh, r, th[137])) < 1e-13
    log("theta(t): ODE, monotone decrease, period 2 pi (re + 1/re)  ok")

    # period averages: quadrature vs closed form; vs sampling in t
    for sh, r in cases[:4] + [("oblate", 0.5), ("prolate", 0.05)]:
        q, c = period_average(sh, r), period_average_closed(sh, r)
        assert abs(q["eta"] - c["eta"]) < 1e-10 * c["eta"] and abs(q["N1"]) < 1e-10 and abs(q["N2"]) < 1e-10
    T = jeffery_period("prolate", 0.5)
    t = np.linspace(0.0, T, 4001)[:-1]
    samp = np.mean([rheology("prolate", 0.5, x)[0] for x in jeffery_theta("prolate", 0.5, t)])
    assert abs(samp - period_average("prolate", 0.5)["eta"]) < 1e-10
    log("period averages: quad = closed form = uniform-t sampling    ok")

    # Simha (1940) isotropic average, non-Brownian part
    for sh, r in cases:
        l0, l1, l2 = mode_eigenvalues(sh, r)
        a_s, a_e = semi_axes(sh, r)
        sim = _simha_nonbrownian(a_s, a_e)
        assert abs((l0 + 2 * l1 + 2 * l2) / 5.0 / sim - 1.0) < 1e-9, (sh, r)
    log("isotropic average = Simha's (J,K,L,M) terms                ok")

    # slender prolate: Hinch & Leal asymptotes (loose)
    for r in (1e-2, 1e-3):
        A, B, C = shape_functions("prolate", r)
        re = 1.0 / r
        ratio = A / (re * re / (2.0 * (np.log(2 * re) - 1.5)))
        log(f"slender r = {r:g}: A / [re^2/(2(ln 2re - 1.5))] = {ratio:.5f}, "
            f"B re^2/(6 ln 2re - 11) = {B * re * re / (6 * np.log(2 * re) - 11):.4f}, C = {C:.5f}")
        assert abs(ratio - 1.0) < 0.05 and abs(C - 2.0) < 0.05
    return True


if __name__ == "__main__":
    _self_check()
    print()
    print("shape    r     [eta]_avg    N1_avg     N2_avg    (closed-form [eta])")
    for sh, r in (("prolate", 0.4), ("prolate", 0.5), ("prolate", 0.7), ("prolate", 0.9), ("oblate", 0.5)):
        q = period_average(sh, r)
        print(f"{sh:8s} {r:4.2f}  {q['eta']:.10f}  {q['N1']: .1e}  {q['N2']: .1e}  "
              f"({period_average_closed(sh, r)['eta']:.10f})")
