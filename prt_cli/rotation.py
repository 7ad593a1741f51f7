"""Rotations of the world frame and their exact action on real SH coefficients.

Direction convention (conventions §4): a rotation R applied to the lighting moves radiance
from direction ω to Rω, i.e. the rotated lighting is L'(ω) = L(R⁻¹ω). All matrices here are
(3, 3) float64 acting on column vectors in the right-handed, +y-up world frame, so a positive
angle turns counter-clockwise when seen from the tip of the axis: +90° about +y carries
+z to +x, +90° about +x carries +y to +z, +90° about +z carries +x to +y.

SH rotation. For every band l there is an orthogonal (2l+1)×(2l+1) matrix D_l(R) with
Y_l(Rω) = D_l(R) Y_l(ω), where Y_l(ω) is the column of the 2l+1 basis functions of band l in
prt's order (m = −l … l, Condon–Shortley phase, conventions §2). D_l is a representation,
D_l(AB) = D_l(A) D_l(B) and D_l(Rᵀ) = D_l(R)ᵀ, and it is exactly the matrix that rotates the
lighting: if L has coefficients c_l then L'(ω) = L(R⁻¹ω) has coefficients

    c'_l = D_l(R) c_l.

D_1 is R itself seen in the basis (−y, z, −x) (prt's Y_1−1, Y_10, Y_11 up to the common factor
√(3/4π)); the higher bands come from the recurrence of Ivanic and Ruedenberg [1] with the
corrections of [2]: each entry of D_l is a fixed combination u·U + v·V + w·W of products of
one entry of D_1 and one of D_{l−1}. The recurrence is unchanged by the sign change
Y_lm → (−1)^m Y_lm, so it applies verbatim to the Condon–Shortley basis once D_1 is written
in it. Improper orthogonal matrices (det R = −1, reflections) are handled through
Y_l(−ω) = (−1)^l Y_l(ω): D_l(R) = (−1)^l D_l(−R), with −R a proper rotation.

Errors: a malformed rotation *parameter* (bad ``--rotate`` text, zero axis or quaternion,
unknown Euler order) raises :class:`~prt_cli.errors.ParameterError`; a wrongly shaped or
non-orthogonal *array* passed by code raises ``ValueError``.

References
[1] J. Ivanic, K. Ruedenberg, "Rotation Matrices for Real Spherical Harmonics. Direct
    Determination by Recursion", J. Phys. Chem. 100(15), 6342–6347, 1996.
[2] J. Ivanic, K. Ruedenberg, "Additions and Corrections" to [1], J. Phys. Chem. A 102(45),
    9099–9100, 1998.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .errors import ParameterError
from .sh import bands_from_coeffs, eval_sh, fibonacci_sphere

#: Largest deviation max|RᵀR − I| accepted from a caller's matrix. Loose enough for a matrix
#: stored in float32 (≈1e-7 per entry); the matrix is then projected onto the nearest
#: orthogonal matrix so that the SH blocks are orthogonal to float64 precision.
ORTHOGONALITY_TOL = 1e-5

_AXES = {"x": 0, "y": 1, "z": 2}

# prt's band-1 functions are (Y1−1, Y10, Y11) = √(3/4π) (−y, z, −x): component order and sign.
_BAND1_COMPONENT = np.array([1, 2, 0])
_BAND1_SIGN = np.array([-1.0, 1.0, -1.0])


# --------------------------------------------------------------------------------------------
# 3×3 rotations


def _radians(degrees: float) -> float:
    """``degrees`` in radians after an exact reduction to (−360, 360): 1e300 degrees is then
    the rotation it names, not whatever cos and sin make of 1.7e298 radians."""
    return math.radians(math.fmod(degrees, 360.0))


def _unit(v: np.ndarray) -> np.ndarray | None:
    """``v`` / ‖v‖, or None for the zero vector; scaled by its largest entry first, so that
    neither 1e300 (whose square overflows to inf: the result would be 0, the identity) nor
    1e-300 (whose square underflows to 0) loses the direction."""
    big = float(np.max(np.abs(v)))
    if big == 0.0:
        return None
    w = v / big
    return w / float(np.linalg.norm(w))


def _axis_rotation(axis: int, degrees: float) -> np.ndarray:
    """Right-handed rotation by ``degrees`` about world axis 0 (x), 1 (y) or 2 (z)."""
    t = _radians(degrees)
    c, s = math.cos(t), math.sin(t)
    i, j = (axis + 1) % 3, (axis + 2) % 3  # (y, z) for x, (z, x) for y, (x, y) for z
    r = np.eye(3)
    r[i, i] = c
    r[i, j] = -s
    r[j, i] = s
    r[j, j] = c
    return r


def rotation_from_euler(degrees_xyz, order: str = "xyz") -> np.ndarray:
    """Rotation from three Euler angles in degrees.

    ``degrees_xyz`` : (3,) float, the angles (rx, ry, rz) about the world x, y and z axes,
    always in that order whatever ``order`` is.
    ``order`` : a permutation of ``"xyz"``, the sequence in which the three rotations are
    applied, each about a *fixed world axis* (extrinsic), right-handed.

    The default ``"xyz"`` rotates first about x, then about y, then about z:

        R = Rz(rz) · Ry(ry) · Rx(rx)

    (the same matrix as intrinsic rotations z, then y′, then x″). ``order="zyx"`` gives
    R = Rx(rx) · Ry(ry) · Rz(rz). Returns (3, 3) float64, proper orthogonal.
    Raises ``ParameterError`` for a bad ``order`` or a non-finite angle.
    """
    key = str(order).lower()
    if sorted(key) != ["x", "y", "z"]:
        raise ParameterError(f"Euler order must be a permutation of 'xyz', got {order!r}")
    angles = _finite_vector(degrees_xyz, 3, "Euler angles")
    r = np.eye(3)
    for name in key:
        r = _axis_rotation(_AXES[name], angles[_AXES[name]]) @ r
    return r


def rotation_from_axis_angle(axis, degrees: float) -> np.ndarray:
    """Right-handed rotation by ``degrees`` about ``axis`` (Rodrigues' formula).

    ``axis`` : (3,) float, any non-zero length (normalised here). ``degrees`` : float.
    Returns (3, 3) float64, proper orthogonal.
    Raises ``ParameterError`` for a zero or non-finite axis or a non-finite angle.
    """
    a = _finite_vector(axis, 3, "rotation axis")
    k = _unit(a)
    if k is None:
        raise ParameterError("rotation axis must be non-zero, got (0, 0, 0)")
    (angle,) = _finite_vector([degrees], 1, "rotation angle")
    t = _radians(angle)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(t) * kx + (1.0 - math.cos(t)) * (kx @ kx)


def rotation_from_quaternion(wxyz) -> np.ndarray:
    """Rotation of the quaternion q = w + xi + yj + zk, given scalar part first.

    ``wxyz`` : (4,) float, any non-zero length (normalised here); q and −q give the same
    rotation. q = (cos(θ/2), sin(θ/2)·k) is the right-handed rotation by θ about the unit k.
    Returns (3, 3) float64, proper orthogonal.
    Raises ``ParameterError`` for a zero or non-finite quaternion.
    """
    q = _unit(_finite_vector(wxyz, 4, "quaternion"))
    if q is None:
        raise ParameterError("quaternion must be non-zero, got (0, 0, 0, 0)")
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _finite_vector(values, n: int, what: str) -> np.ndarray:
    """``values`` as (n,) float64, or ``ParameterError`` naming ``what``."""
    try:
        v = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be {n} numbers, got {values!r}") from None
    if v.shape != (n,):
        raise ParameterError(f"{what} must be {n} numbers, got {v.size}")
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"{what} must be finite, got {tuple(float(x) for x in v)}")
    return v


_FORMS = "RX,RY,RZ (Euler degrees), x:DEG, y:DEG, z:DEG, axis:X,Y,Z,DEG or quat:W,X,Y,Z"


def parse_rotation(text: str | None) -> np.ndarray:
    """Parse the command line's ``--rotate`` value into a (3, 3) float64 rotation.

    Accepted forms (angles in degrees, right-handed, spaces allowed, prefixes in any case):

    - ``"RX,RY,RZ"``: Euler angles, extrinsic x then y then z, R = Rz·Ry·Rx
      (see :func:`rotation_from_euler`);
    - ``"x:DEG"``, ``"y:DEG"``, ``"z:DEG"``: one rotation about a world axis;
    - ``"axis:X,Y,Z,DEG"``: ``DEG`` about the axis (X, Y, Z), any non-zero length;
    - ``"quat:W,X,Y,Z"``: a quaternion, scalar first, normalised.

    ``None``, ``""`` or blanks give the identity. Anything else raises a one-line
    ``ParameterError`` naming the ``rotation`` parameter (``rotation: …``; the command line
    shows ``--rotate: …``). The matrix R moves radiance from ω to Rω (conventions §4):
    ``"y:90"`` carries light from +z to +x.
    """
    if text is None:
        return np.eye(3)
    if not isinstance(text, str):
        raise ParameterError("{rotation}: expected text, got {got}", got=type(text).__name__)
    s = text.strip()
    if not s:
        return np.eye(3)
    head, sep, body = s.partition(":")
    form = head.strip().lower() if sep else ""
    try:
        if not sep:
            values = _parse_numbers(s, 3, "Euler angles RX,RY,RZ", s)
            return rotation_from_euler(values, "xyz")
        if form in _AXES:
            (deg,) = _parse_numbers(body, 1, f"'{form}:DEG' angle", s)
            return _axis_rotation(_AXES[form], deg)
        if form == "axis":
            values = _parse_numbers(body, 4, "'axis:X,Y,Z,DEG' values", s)
            return rotation_from_axis_angle(values[:3], values[3])
        if form in ("quat", "q"):
            values = _parse_numbers(body, 4, "'quat:W,X,Y,Z' values", s)
            return rotation_from_quaternion(values)
    except ParameterError as err:
        if "rotation" in err.params:
            raise
        raise ParameterError("{rotation}: {problem} in {text!r}", problem=err.message,
                             text=s) from None
    raise ParameterError("{rotation}: unknown form {form!r} in {text!r}; use {forms}",
                         form=head.strip(), text=s, forms=_FORMS)


def _parse_numbers(body: str, n: int, what: str, whole: str) -> list[float]:
    """Split ``body`` on commas into exactly ``n`` finite floats (``ParameterError`` otherwise)."""
    parts = [p.strip() for p in body.split(",")]
    if len(parts) != n or any(p == "" for p in parts):
        count = len([p for p in parts if p])
        raise ParameterError(
            "{rotation}: expected {n} comma-separated {what}, got {count} in {whole!r}; "
            "use {forms}", n=n, what=what, count=count, whole=whole, forms=_FORMS)
    out = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise ParameterError("{rotation}: {p!r} is not a number in {whole!r}", p=p,
                                 whole=whole) from None
        if not math.isfinite(v):
            raise ParameterError("{rotation}: {p!r} is not a finite number in {whole!r}", p=p,
                                 whole=whole)
        out.append(v)
    return out


# --------------------------------------------------------------------------------------------
# SH rotation


def _checked_orthogonal(R) -> np.ndarray:
    """``R`` as a (3, 3) float64 orthogonal matrix (nearest one, by polar decomposition)."""
    r = np.asarray(R, dtype=np.float64)
    if r.shape != (3, 3):
        raise ValueError(f"rotation matrix must have shape (3, 3), got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("rotation matrix has non-finite entries")
    err = float(np.max(np.abs(r.T @ r - np.eye(3))))
    if err > ORTHOGONALITY_TOL:
        raise ValueError(f"rotation matrix is not orthogonal: max|RᵀR − I| = {err:.3g}")
    u, _, vt = np.linalg.svd(r)
    return u @ vt


@functools.lru_cache(maxsize=None)
def _recurrence_tables(l: int):
    """Band-l constants of the Ivanic–Ruedenberg recurrence ([1] eq. 8.1 with [2]'s table).

    Rows are m = −l … l, columns n = −l … l. Returns (u, v, w) as (2l+1, 2l+1) arrays and,
    for V and W, the rows a of P(±1, l, a, n) they read (as indices into the padded table of
    :func:`_band_block`, which holds a = −l−1 … l+1) and the weights of those rows.
    """
    m = np.arange(-l, l + 1)
    mm = m[:, None].astype(np.float64)
    am = np.abs(mm)
    d = (mm == 0).astype(np.float64)
    n = np.arange(-l, l + 1)[None, :]
    denom = np.where(np.abs(n) < l, (l + n) * (l - n), 2 * l * (2 * l - 1)).astype(np.float64)
    u = np.sqrt((l + mm) * (l - mm) / denom)
    v = 0.5 * np.sqrt((1 + d) * (l + am - 1) * (l + am) / denom) * (1 - 2 * d)
    w = -0.5 * np.sqrt((l - am - 1) * (l - am) / denom) * (1 - d)

    # V = α·P(+1, l, a⁺, n) + β·P(−1, l, a⁻, n);  W likewise with γ, δ ([2]'s corrected table).
    one = m == 1
    neg_one = m == -1
    pos, neg = m > 0, m < 0
    v_ap = np.where(pos, m - 1, np.where(neg, m + 1, 1))
    v_am = np.where(pos, -m + 1, np.where(neg, -m - 1, -1))
    v_alpha = np.where(pos, np.where(one, math.sqrt(2.0), 1.0), np.where(neg & neg_one, 0.0, 1.0))
    v_beta = np.where(pos, np.where(one, 0.0, -1.0), np.where(neg & neg_one, math.sqrt(2.0), 1.0))
    w_ap = np.where(pos, m + 1, np.where(neg, m - 1, 0))
    w_am = np.where(pos, -m - 1, np.where(neg, -m + 1, 0))
    w_gamma = np.where(m == 0, 0.0, 1.0)
    w_delta = np.where(pos, 1.0, np.where(neg, -1.0, 0.0))
    off = l + 1  # padded row index of a is a + l + 1
    return (
        u, v, w,
        v_ap + off, v_am + off, v_alpha[:, None], v_beta[:, None],
        w_ap + off, w_am + off, w_gamma[:, None], w_delta[:, None],
    )


def _band_block(l: int, r1: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """D_l from D_1 (``r1``, (3, 3), index j+1 for j = −1, 0, 1) and D_{l−1} (``prev``)."""
    u, v, w, vp, vm, va, vb, wp, wm, wg, wd = _recurrence_tables(l)
    # e[a + l + 1, b + l − 1] = D_{l−1}[a, b], zero for |a| ≥ l (those rows only meet zero u, w).
    e = np.zeros((2 * l + 3, 2 * l - 1))
    e[2:-2] = prev
    first, last = e[:, :1], e[:, -1:]  # columns b = −(l−1) and b = l−1
    # p[i + 1][a + l + 1, n + l] = P(i, l, a, n) of [1]:
    #   |n| < l: R_i0 D_{l−1}[a, n];  n = l: R_i1 D[a, l−1] − R_i,−1 D[a, −l+1];
    #   n = −l: R_i1 D[a, −l+1] + R_i,−1 D[a, l−1].
    p = np.empty((3, 2 * l + 3, 2 * l + 1))
    ri_m1, ri_0, ri_p1 = (r1[:, j, None, None] for j in range(3))
    p[:, :, 1:-1] = ri_0 * e
    p[:, :, -1:] = ri_p1 * last - ri_m1 * first
    p[:, :, :1] = ri_p1 * first + ri_m1 * last
    big_u = p[1, 1:-1]
    big_v = va * p[2, vp] + vb * p[0, vm]
    big_w = wg * p[2, wp] + wd * p[0, wm]
    return u * big_u + v * big_v + w * big_w


def sh_rotation_blocks(R, n_bands: int) -> list[np.ndarray]:
    """Exact SH rotation blocks D_0 … D_{n−1} of the orthogonal matrix ``R``.

    ``R`` : (3, 3) float, orthogonal (det +1 rotation or det −1 rotation-reflection; a
    matrix within ``ORTHOGONALITY_TOL`` is projected onto the nearest orthogonal one).
    ``n_bands`` : int ≥ 0. Returns a list of ``n_bands`` float64 arrays, block l of shape
    (2l+1, 2l+1) with rows and columns in prt's order m = −l … l.

    The lighting rotated by R, L'(ω) = L(R⁻¹ω) (conventions §4), has coefficients
    ``c'_l = D_l @ c_l``; equivalently Y_l(Rω) = D_l Y_l(ω). Blocks are orthogonal, with
    det D_l = 1 for rotations and (−1)^l for reflections. Ivanic–Ruedenberg recurrence [1, 2];
    one vectorised step per band, exact to rounding for every band count.
    Raises ``ValueError`` for a badly shaped or non-orthogonal ``R`` or a negative band count.
    """
    nb = int(n_bands)
    if nb != n_bands or nb < 0:
        raise ValueError(f"n_bands must be a whole number ≥ 0, got {n_bands!r}")
    r = _checked_orthogonal(R)
    reflect = np.linalg.det(r) < 0.0
    if reflect:
        r = -r  # a proper rotation; D_l(R) = (−1)^l D_l(−R)
    blocks: list[np.ndarray] = []
    if nb == 0:
        return blocks
    blocks.append(np.ones((1, 1)))
    if nb == 1:
        return blocks
    idx = _BAND1_COMPONENT
    r1 = _BAND1_SIGN[:, None] * r[np.ix_(idx, idx)] * _BAND1_SIGN[None, :]
    blocks.append(r1)
    for l in range(2, nb):
        blocks.append(_band_block(l, r1, blocks[-1]))
    if reflect:
        for l in range(1, nb, 2):
            blocks[l] = -blocks[l]
    return blocks


def sh_rotation_matrix(R, n_bands: int) -> np.ndarray:
    """The block-diagonal (n², n²) float64 matrix of :func:`sh_rotation_blocks`.

    ``c' = M @ c`` rotates a coefficient vector (n²,) in prt's flat order ``l(l+1)+m``.
    """
    nb = int(n_bands)
    out = np.zeros((nb * nb, nb * nb))
    for l, block in enumerate(sh_rotation_blocks(R, nb)):
        s = l * l
        out[s : s + 2 * l + 1, s : s + 2 * l + 1] = block
    return out


def sh_rotation_matrix_slow(R, n_bands: int, n_dirs: int | None = None) -> np.ndarray:
    """Reference for testing: the (n², n²) matrix M with Y(Rω) = M Y(ω), fitted by least squares.

    Evaluates :func:`~prt_cli.sh.eval_sh` at ``n_dirs`` Fibonacci directions ω (default
    2n² + 32) and at Rω and solves for M; independent of the recurrence, slow, and accurate
    to about 1e-12 up to 16 bands. ``R`` : (3, 3) orthogonal.
    """
    r = _checked_orthogonal(R)
    nb = int(n_bands)
    dirs = fibonacci_sphere(n_dirs if n_dirs is not None else 2 * nb * nb + 32)
    y = eval_sh(dirs, nb)
    y_rot = eval_sh(dirs @ r.T, nb)
    mt, *_ = np.linalg.lstsq(y, y_rot, rcond=None)  # y @ Mᵀ = y_rot
    return mt.T


def rotate_coeffs(coeffs, R) -> np.ndarray:
    """Rotate SH coefficients by ``R``: the coefficients of L'(ω) = L(R⁻¹ω).

    ``coeffs`` : (n², ...) float, coefficient axis first (e.g. lighting (n², 3)).
    ``R`` : (3, 3) orthogonal. Returns float64 of the same shape, ``c'_l = D_l @ c_l``
    per band (see :func:`sh_rotation_blocks`). A lighting ``--rotate y:90`` moves a light
    at +z to +x. Raises ``ValueError`` if the first axis is not a whole number of bands.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    if c.ndim == 0:
        raise ValueError("coeffs must have a coefficient axis, got a scalar")
    nb = bands_from_coeffs(c.shape[0])
    flat = c.reshape(c.shape[0], -1)
    out = np.empty_like(flat)
    for l, block in enumerate(sh_rotation_blocks(R, nb)):
        s = l * l
        out[s : s + 2 * l + 1] = block @ flat[s : s + 2 * l + 1]
    return out.reshape(c.shape)
