"""Arithmetic whose results are the same bits on every CPU: the simulator computes with these only.

numpy's ``sin``/``cos``/``arctan2``/``power`` dispatch to SIMD kernels chosen at run time (AVX-512
SVML, AVX2, baseline), and ``@``/``dot``/``linalg.norm`` of a vector go to OpenBLAS, whose kernels
per CPU use FMA or not and sum in different orders; all of them may differ in the last bit from one
machine to the next, and glibc's ``math`` module picks FMA variants per CPU too. Elementwise
``+ - * /`` and ``sqrt`` are correctly rounded by IEEE 754 whatever the SIMD width, and numpy never
fuses two ufuncs into an FMA, so everything here is built from those alone, in a fixed order.

The functions are a few ulp from the correctly rounded value, which the simulator does not need;
it needs the same value everywhere.
"""

from __future__ import annotations

import math

import numpy as np

PI = math.pi
HALF_PI = math.pi / 2
DEG = math.pi / 180.0

# pi/2 in three parts of at most 33 significant bits, so k * part is exact for |k| < 2**20 and the
# reduction x - k*pi/2 loses nothing for the angles the simulator uses (|x| well below 1e5 rad).
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_TWO_OVER_PI = 2.0 / math.pi

# Taylor coefficients of sin and cos, highest order first (|r| <= pi/4: truncation error < 1e-19).
_SIN = [(-1.0) ** i / math.factorial(2 * i + 1) for i in range(8, -1, -1)]  # r^17 .. r^1
_COS = [(-1.0) ** i / math.factorial(2 * i) for i in range(9, -1, -1)]  # r^18 .. r^0
# arctan series terms up to x^25 after two argument halvings (|x| <= tan(pi/16) ~ 0.2).
_ATAN = [(-1.0) ** i / (2 * i + 1) for i in range(12, -1, -1)]


def _horner(coeffs: list[float], x: np.ndarray) -> np.ndarray:
    acc = np.full_like(x, coeffs[0])
    for c in coeffs[1:]:
        acc = acc * x + c
    return acc


def _reduce(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = np.rint(x * _TWO_OVER_PI)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    return r, np.mod(k, 4.0).astype(np.int64)


def sincos(x) -> tuple[np.ndarray, np.ndarray]:
    """``(sin x, cos x)`` elementwise, as float64 arrays (0-d for a scalar)."""
    x = np.asarray(x, dtype=np.float64)
    r, q = _reduce(x)
    r2 = r * r
    s = _horner(_SIN, r2) * r
    c = _horner(_COS, r2)
    sin = np.where(q == 0, s, np.where(q == 1, c, np.where(q == 2, -s, -c)))
    cos = np.where(q == 0, c, np.where(q == 1, -s, np.where(q == 2, -c, s)))
    return sin, cos


def sin(x) -> np.ndarray:
    return sincos(x)[0]


def cos(x) -> np.ndarray:
    return sincos(x)[1]


def atan2(y, x) -> np.ndarray:
    """``arctan2(y, x)`` elementwise in (-pi, pi]; 0 for (0, 0)."""
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    ax, ay = np.abs(x), np.abs(y)
    big = np.maximum(ax, ay)
    a = np.minimum(ax, ay) / np.where(big > 0, big, 1.0)  # in [0, 1]
    for _ in range(2):  # atan(a) = 2 atan(a / (1 + sqrt(1 + a^2)))
        a = a / (1.0 + np.sqrt(1.0 + a * a))
    theta = 4.0 * (_horner(_ATAN, a * a) * a)
    theta = np.where(ay > ax, HALF_PI - theta, theta)
    theta = np.where(x < 0, PI - theta, theta)
    return np.where(y < 0, -theta, theta)


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (..., 3) arrays, summed left to right."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack(
        [a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
         a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
         a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis, summed left to right."""
    v = np.asarray(v, dtype=np.float64)
    acc = v[..., 0] * v[..., 0]
    for j in range(1, v.shape[-1]):
        acc = acc + v[..., j] * v[..., j]
    return np.sqrt(acc)


def hypot(x, y) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    return np.sqrt(x * x + y * y)


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for (..., n, k) @ (k, m) (or (N, k) points times a k x m matrix), summed in k order."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    out = a[..., :, 0:1] * b[0:1, :]
    for j in range(1, a.shape[-1]):
        out = out + a[..., :, j:j + 1] * b[j:j + 1, :]
    return out


def apply(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) points transformed by a 4x4 matrix."""
    return matmul(points, t[:3, :3].T) + t[:3, 3]


def matrix(rotation: np.ndarray, translation) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def rotation_zyx(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, as :func:`dynbench.datasets.transforms.rotation_zyx`."""
    (sy, sp, sr), (cy, cp, cr) = sincos(np.array([yaw, pitch, roll], dtype=np.float64))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return matmul(matmul(rz, ry), rx)


def quat_from_rotation(m: np.ndarray) -> np.ndarray:
    """``(qw, qx, qy, qz)`` with ``qw >= 0``, the same branches as the file contract's converter."""
    m = np.asarray(m, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s])
    q = q / norm(q)
    return -q if q[0] < 0 else q


def invert(t: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    r = np.asarray(t, dtype=np.float64)[:3, :3]
    return matrix(r.T, -matmul(r.T, t[:3, 3:4])[:, 0])


def rotation_from_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_matrix(v: np.ndarray) -> np.ndarray:
    """4x4 matrix of a ``tx ty tz qw qx qy qz`` vector."""
    return matrix(rotation_from_quat(v[3:7]), v[:3])


def pose_vector(t: np.ndarray) -> np.ndarray:
    """``tx ty tz qw qx qy qz`` of a 4x4 matrix."""
    return np.concatenate([t[:3, 3], quat_from_rotation(t[:3, :3])])
