"""State spaces: the box R^d, SE(2) and SE(3), with batched metric and interpolation.

Every method takes and returns arrays: states are ``float64[N, D]``, distances are
``float64[N]``. A space owns its metric, its geodesic interpolation and its measure,
which the PRM* radius needs (OMPL's ``StateSpace`` plays the same role).

Metrics
-------
* ``BoxSpace``: Euclidean.
* ``SE2Space``: ``d = sqrt(|dp|^2 + (w * dtheta)^2)`` with ``dtheta`` the wrapped angle
  difference in ``[0, pi]`` and ``w = rotation_weight`` (length per radian).
* ``SE3Space``: ``d = sqrt(|dp|^2 + (w * angle)^2)`` with ``angle = 2 acos(|q1 . q2|)``,
  the rotation angle in ``[0, pi]`` between the two orientations.

The rotation weight converts radians into the units of translation: a sensible value is
the distance the robot's farthest body point moves per radian, i.e. its radius. The
default of 0.1 suits robots about 0.1 units across in the unit square or cube. Because
both metrics combine translation and rotation in quadrature, geodesics are straight
lines in translation and constant-speed rotations, so ``interpolate`` is exact and
``distance(a, interpolate(a, b, t)) == t * distance(a, b)``.

Neighbour search uses :meth:`StateSpace.embed`, a Euclidean embedding whose distances
never exceed the true metric (exact for the box and SE(2)), so KD-tree candidates can
be filtered by the exact metric without missing any neighbour.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from cprm.errors import CprmInputError

FloatArray = NDArray[np.float64]

TWO_PI = 2.0 * math.pi


#: How far from 1 the norm of a user-given quaternion may be (typed to 3-4 decimals).
QUATERNION_TOLERANCE = 1e-3


def wrap_angle(theta: ArrayLike) -> FloatArray:
    """Wrap angles to ``[-pi, pi)``."""
    return (np.asarray(theta, dtype=np.float64) + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True)
class Embedding:
    """Points for a KD-tree whose Euclidean distances lower-bound the space's metric.

    ``owner[i]`` is the state each point stands for (SE(3) stores two antipodal copies
    of each quaternion); ``boxsize`` is the periodic box for ``scipy.spatial.cKDTree``
    or ``None``; ``exact`` says whether embedded distances equal the metric.
    """

    points: FloatArray
    owner: NDArray[np.intp]
    boxsize: FloatArray | None
    exact: bool


class StateSpace(ABC):
    """A configuration space with batched sampling, metric and interpolation."""

    name: str
    #: Length of a state vector.
    dim: int
    #: Dimension of the manifold, the ``d`` of the PRM* radius formula.
    manifold_dim: int

    def __init__(self, bounds: ArrayLike):
        b = np.asarray(bounds, dtype=np.float64)
        if b.ndim != 2 or b.shape[1] != 2 or not np.all(np.isfinite(b)) or np.any(b[:, 1] <= b[:, 0]):
            raise CprmInputError(f"space bounds must be finite [[lo, hi], ...] with lo < hi, got {b.tolist()}")
        #: Bounds of the translational part, ``float[d_work, 2]``.
        self.bounds: FloatArray = b
        self.workspace_dim: int = b.shape[0]

    # -- the interface -------------------------------------------------------------
    @abstractmethod
    def sample_uniform(self, n: int, rng: np.random.Generator) -> FloatArray:
        """``n`` states drawn uniformly (with respect to :meth:`volume`'s measure)."""

    @abstractmethod
    def distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Metric between paired states (broadcasting like numpy)."""

    @abstractmethod
    def interpolate(self, a: ArrayLike, b: ArrayLike, t: ArrayLike) -> FloatArray:
        """The state a fraction ``t`` of the way along the geodesic from ``a`` to ``b``."""

    @abstractmethod
    def volume(self) -> float:
        """Measure of the whole space under its metric (for the PRM* radius)."""

    @abstractmethod
    def embed(self, x: FloatArray) -> Embedding:
        """A KD-tree embedding of states ``x`` (see :class:`Embedding`)."""

    @abstractmethod
    def normalize(self, x: FloatArray) -> FloatArray:
        """Canonical form of states (wrapped angles, unit quaternions)."""

    def workspace_lipschitz(self, lever_arm: float) -> float:
        """Bound on how far a body point ``lever_arm`` from the origin moves per unit of metric.

        Translation moves it one-for-one and a rotation by ``a`` radians moves it at
        most ``lever_arm * a``; with ``d^2 = |dp|^2 + (w a)^2`` Cauchy-Schwarz gives
        ``|dp| + lever_arm * a <= sqrt(1 + (lever_arm / w)^2) * d``.
        """
        weight = getattr(self, "rotation_weight", None)
        if weight is None:
            return 1.0
        return math.sqrt(1.0 + (lever_arm / weight) ** 2)

    def position(self, x: FloatArray) -> FloatArray:
        """The translational part of states, ``float[N, d_work]``."""
        return x[..., : self.workspace_dim]

    def rotation_matrices(self, x: FloatArray) -> FloatArray | None:
        """Body-to-world rotations ``float[N, d_work, d_work]``, or ``None`` for points."""
        return None

    # -- shared helpers ------------------------------------------------------------
    def extent(self) -> float:
        """The largest distance between two states: the bounds' diagonal combined with
        the largest rotation (pi radians, weighted)."""
        diagonal = float(np.linalg.norm(self.bounds[:, 1] - self.bounds[:, 0]))
        return math.hypot(diagonal, math.pi * getattr(self, "rotation_weight", 0.0))

    def check_state(self, x: ArrayLike, what: str = "state") -> FloatArray:
        """Check states given by a user and return them as ``float64[N, D]``.

        Raises :class:`CprmInputError` naming ``what`` for a wrong dimension, NaN or
        infinity, or a position outside the bounds.
        """
        arr = np.asarray(x, dtype=np.float64)
        single = arr.ndim == 1
        arr2 = arr.reshape(1, -1) if single else arr
        if arr2.ndim != 2 or arr2.shape[1] != self.dim:
            got = arr.shape[-1] if arr.ndim else 0
            raise CprmInputError(
                f"{what} has dimension {got}, but the {self.name} space needs {self.dim} values"
            )
        bad = ~np.all(np.isfinite(arr2), axis=1)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise CprmInputError(f"{what} {format_state(arr2[i])} contains NaN or infinity")
        pos = self.position(arr2)
        out = np.any((pos < self.bounds[:, 0]) | (pos > self.bounds[:, 1]), axis=1)
        if np.any(out):
            i = int(np.flatnonzero(out)[0])
            raise CprmInputError(
                f"{what} {format_state(arr2[i])} is out of bounds {self.bounds.tolist()}"
            )
        self._check_rotation(arr2, what)
        return self.normalize(arr2)

    def _check_rotation(self, x: FloatArray, what: str) -> None:  # noqa: B027 - a hook most spaces need not fill
        """Refuse user-given orientations that are not what the space expects (SE(3))."""

    def _sample_positions(self, n: int, rng: np.random.Generator) -> FloatArray:
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        return lo + (hi - lo) * rng.random((n, self.workspace_dim))

    def _position_volume(self) -> float:
        return float(np.prod(self.bounds[:, 1] - self.bounds[:, 0]))

    def to_dict(self) -> dict:
        """A JSON-ready description (used in results and checkpoints)."""
        out = {"name": self.name, "bounds": self.bounds.tolist()}
        if hasattr(self, "rotation_weight"):
            out["rotation_weight"] = self.rotation_weight
        return out


def _check_rotation_weight(weight: float) -> float:
    if not (weight > 0 and math.isfinite(weight)):
        raise CprmInputError(f"rotation_weight must be a positive number, got {weight}")
    return float(weight)


def format_state(x: ArrayLike) -> str:
    """A state as "(v1, v2, ...)" for error messages."""
    return "(" + ", ".join(f"{v:.6g}" for v in np.asarray(x).ravel()) + ")"


class BoxSpace(StateSpace):
    """The axis-aligned box R^d with the Euclidean metric (a point robot's space)."""

    def __init__(self, bounds: ArrayLike):
        super().__init__(bounds)
        self.dim = self.manifold_dim = self.workspace_dim
        self.name = f"R{self.dim}"

    @classmethod
    def unit(cls, d: int) -> BoxSpace:
        """The unit box [0, 1]^d."""
        return cls([[0.0, 1.0]] * d)

    def sample_uniform(self, n: int, rng: np.random.Generator) -> FloatArray:
        return self._sample_positions(n, rng)

    def distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        diff = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
        return np.sqrt(np.einsum("...i,...i->...", diff, diff))

    def interpolate(self, a: ArrayLike, b: ArrayLike, t: ArrayLike) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        out = np.multiply(np.asarray(t, dtype=np.float64)[..., None], np.subtract(b, a))
        out += a
        return out

    def volume(self) -> float:
        return self._position_volume()

    def embed(self, x: FloatArray) -> Embedding:
        return Embedding(np.asarray(x, dtype=np.float64), np.arange(len(x)), None, True)

    def normalize(self, x: FloatArray) -> FloatArray:
        return np.asarray(x, dtype=np.float64)


class SE2Space(StateSpace):
    """SE(2) states ``(x, y, theta)``; theta wraps to ``[-pi, pi)``."""

    manifold_dim = 3
    dim = 3
    name = "SE2"

    def __init__(self, bounds: ArrayLike = ((0.0, 1.0), (0.0, 1.0)), rotation_weight: float = 0.1):
        super().__init__(bounds)
        if self.workspace_dim != 2:
            raise CprmInputError(f"SE2 bounds must have 2 rows, got {self.workspace_dim}")
        self.rotation_weight = _check_rotation_weight(rotation_weight)

    def sample_uniform(self, n: int, rng: np.random.Generator) -> FloatArray:
        pos = self._sample_positions(n, rng)
        theta = rng.uniform(-math.pi, math.pi, size=(n, 1))
        return np.hstack([pos, theta])

    def angle_difference(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Signed shortest rotation from ``a``'s heading to ``b``'s, in ``[-pi, pi)``."""
        return wrap_angle(np.asarray(b, dtype=np.float64)[..., 2] - np.asarray(a, dtype=np.float64)[..., 2])

    def distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        if a.ndim == 2 and a.shape == b.shape and a.shape[1] == 3:  # batches of motions: one compiled pass
            return _se2_distances(a, b, self.rotation_weight)
        dp = b[..., :2] - a[..., :2]
        dth = self.rotation_weight * self.angle_difference(a, b)
        return np.sqrt(np.einsum("...i,...i->...", dp, dp) + dth * dth)

    def interpolate(self, a: ArrayLike, b: ArrayLike, t: ArrayLike) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        pos = a[..., :2] + t[..., None] * (b[..., :2] - a[..., :2])
        theta = wrap_angle(a[..., 2] + t * self.angle_difference(a, b))
        return np.concatenate([pos, theta[..., None]], axis=-1)

    def volume(self) -> float:
        return self._position_volume() * TWO_PI * self.rotation_weight

    def embed(self, x: FloatArray) -> Embedding:
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        ext = hi - lo
        pts = np.empty_like(x, dtype=np.float64)
        pts[:, :2] = x[:, :2] - lo
        # The periodic box in theta makes KD-tree distances equal the wrapped metric;
        # positions get a box twice their extent, so they never wrap.
        period = TWO_PI * self.rotation_weight
        pts[:, 2] = np.mod((wrap_angle(x[:, 2]) + math.pi) * self.rotation_weight, period)
        boxsize = np.array([2 * ext[0], 2 * ext[1], period])
        return Embedding(pts, np.arange(len(x)), boxsize, True)

    def normalize(self, x: FloatArray) -> FloatArray:
        out = np.array(x, dtype=np.float64)
        out[..., 2] = wrap_angle(out[..., 2])
        return out

    def rotation_matrices(self, x: FloatArray) -> FloatArray:
        c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
        return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)



class SE3Space(StateSpace):
    """SE(3) states ``(x, y, z, qw, qx, qy, qz)`` with a unit quaternion (scalar first)."""

    manifold_dim = 6
    dim = 7
    name = "SE3"

    def __init__(
        self, bounds: ArrayLike = ((0.0, 1.0), (0.0, 1.0), (0.0, 1.0)), rotation_weight: float = 0.1
    ):
        super().__init__(bounds)
        if self.workspace_dim != 3:
            raise CprmInputError(f"SE3 bounds must have 3 rows, got {self.workspace_dim}")
        self.rotation_weight = _check_rotation_weight(rotation_weight)

    def sample_uniform(self, n: int, rng: np.random.Generator) -> FloatArray:
        pos = self._sample_positions(n, rng)
        # A normalised 4D Gaussian is uniform on S^3, hence Haar-uniform on SO(3).
        q = rng.standard_normal((n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return np.hstack([pos, q])

    @staticmethod
    def _quat_dot(a: FloatArray, b: FloatArray) -> FloatArray:
        return np.einsum("...i,...i->...", a[..., 3:7], b[..., 3:7])

    def rotation_angle(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Angle in ``[0, pi]`` of the rotation taking ``a``'s orientation to ``b``'s."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        dot = np.clip(np.abs(self._quat_dot(a, b)), 0.0, 1.0)
        return 2.0 * np.arccos(dot)

    def distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        dp = b[..., :3] - a[..., :3]
        rot = self.rotation_weight * self.rotation_angle(a, b)
        return np.sqrt(np.einsum("...i,...i->...", dp, dp) + rot * rot)

    def interpolate(self, a: ArrayLike, b: ArrayLike, t: ArrayLike) -> FloatArray:
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        a, b, t = np.broadcast_arrays(a, b, t[..., None])
        t = t[..., 0]
        pos = a[..., :3] + t[..., None] * (b[..., :3] - a[..., :3])
        qa, qb = a[..., 3:7], b[..., 3:7]
        dot = np.einsum("...i,...i->...", qa, qb)
        # Slerp along the shorter arc: q and -q are the same rotation.
        sign = np.where(dot < 0.0, -1.0, 1.0)
        qb = qb * sign[..., None]
        dot = np.clip(dot * sign, -1.0, 1.0)
        omega = np.arccos(dot)
        sin_omega = np.sin(omega)
        near = sin_omega < 1e-9
        safe = np.where(near, 1.0, sin_omega)
        wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * omega) / safe)
        wb = np.where(near, t, np.sin(t * omega) / safe)
        q = wa[..., None] * qa + wb[..., None] * qb
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        return np.concatenate([pos, q], axis=-1)

    def _check_rotation(self, x: FloatArray, what: str) -> None:
        """A user's quaternion must be unit length to 3 decimals (typed rounding passes;
        it is then normalised): a wrong one is more likely a mistake than a rotation."""
        norm = np.linalg.norm(x[:, 3:7], axis=1)
        bad = np.abs(norm - 1.0) > QUATERNION_TOLERANCE
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise CprmInputError(f"{what} {format_state(x[i])}: quaternion (qw, qx, qy, qz) has norm {norm[i]:.4g}, "
                                 f"not 1; give a unit quaternion")

    def volume(self) -> float:
        # SO(3) = S^3 / {+-1}; with the rotation angle as metric S^3 has radius 2, so
        # vol(SO(3)) = (2 pi^2 * 2^3) / 2 = 8 pi^2, scaled by w^3 for the weighted metric.
        return self._position_volume() * 8.0 * math.pi**2 * self.rotation_weight**3

    def embed(self, x: FloatArray) -> Embedding:
        # |q1 - q2| = 2 sin(angle / 4) <= angle / 2, so scaling quaternions by 2w gives
        # chord distances <= w * angle: a lower bound. Both signs of q are stored so the
        # nearer copy is always found.
        n = len(x)
        q = x[:, 3:7] * (2.0 * self.rotation_weight)
        pts = np.vstack([np.hstack([x[:, :3], q]), np.hstack([x[:, :3], -q])])
        return Embedding(pts, np.concatenate([np.arange(n), np.arange(n)]), None, False)

    def normalize(self, x: FloatArray) -> FloatArray:
        out = np.array(x, dtype=np.float64)
        norm = np.linalg.norm(out[..., 3:7], axis=-1, keepdims=True)
        if np.any(norm < 1e-12):
            raise CprmInputError("SE3 state has a zero quaternion; orientation (qw, qx, qy, qz) must be non-zero")
        out[..., 3:7] /= norm
        return out

    def rotation_matrices(self, x: FloatArray) -> FloatArray:
        return quaternion_matrices(x[..., 3:7])


def quaternion_matrices(q: FloatArray) -> FloatArray:
    """Rotation matrices ``float[..., 3, 3]`` of unit quaternions ``q[..., 4]`` (scalar first)."""
    w, i, j, k = (q[..., c] for c in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (j * j + k * k), 2 * (i * j - k * w), 2 * (i * k + j * w)], -1),
            np.stack([2 * (i * j + k * w), 1 - 2 * (i * i + k * k), 2 * (j * k - i * w)], -1),
            np.stack([2 * (i * k - j * w), 2 * (j * k + i * w), 1 - 2 * (i * i + j * j)], -1),
        ],
        -2,
    )


def space_from_dict(spec: dict) -> StateSpace:
    """Inverse of :meth:`StateSpace.to_dict`."""
    name = spec.get("name")
    if name == "SE2":
        return SE2Space(spec["bounds"], spec.get("rotation_weight", 0.1))
    if name == "SE3":
        return SE3Space(spec["bounds"], spec.get("rotation_weight", 0.1))
    if isinstance(name, str) and name.startswith("R"):
        return BoxSpace(spec["bounds"])
    raise CprmInputError(f"unknown state space name {name!r}; expected R2, R3, SE2 or SE3")


@numba.njit(cache=True, nogil=True)
def _se2_distances(a: np.ndarray, b: np.ndarray, weight: float) -> np.ndarray:
    """:meth:`SE2Space.distance` of ``a[m]`` and ``b[m]`` without numpy's temporaries
    (roadmaps measure hundreds of thousands of candidate motions a build)."""
    out = np.empty(a.shape[0])
    for k in range(a.shape[0]):
        dx = b[k, 0] - a[k, 0]
        dy = b[k, 1] - a[k, 1]
        dth = weight * ((b[k, 2] - a[k, 2] + math.pi) % TWO_PI - math.pi)
        out[k] = math.sqrt(dx * dx + dy * dy + dth * dth)
    return out
