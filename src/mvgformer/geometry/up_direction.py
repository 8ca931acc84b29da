"""The world's up direction from the cameras' orientations, with its uncertainty.

**What one camera says.** A camera mounted upright (little roll) that looks level or down at
the people has the world's up in its own y-z plane, between its image-up and its reversed
optical axis: ``up = cos(p) (-y) - sin(p) z`` with ``p`` its pitch below the horizon (x, y, z
the rows of R: the camera's axes in the world). So each camera puts up on an arc of a great
circle, pitch ``p`` in :data:`PITCH_RANGE` (-30 to 100 deg: looking up a little to straight
down, or a little past it, as a ceiling camera turned in its image plane may). The arc holds
all three cues at once: up is perpendicular to the camera's x axis (the great circle; the
distance off it is the camera's roll), and the image-up ``-y`` and the viewing direction ``z``
say which part of the circle (up . z <= 0 for a camera looking level or down, which tells the
sign for ceiling cameras whose image-up is horizontal).

**Combining them.** The estimate is the direction ``u`` that minimises the robust cost
``sum_i min(d_i(u)^2 / (2 s^2), T)``, ``d_i`` the angle from ``u`` to camera i's arc, ``s`` the
cameras' roll scale: a truncated quadratic (an M-estimator: a camera further than 4 s from the
others' answer, such as a portrait camera rolled 90 deg, costs a constant ``T = 8`` and cannot
pull the result). It is minimised globally over a sphere grid (20000 directions, 1.4 deg apart)
and refined on two local grids, then by the least-squares direction perpendicular to the
inliers' x axes when that is as good (exact for cameras without roll). A global search, since
reweighting from a start stays in the wrong basin when a rolled camera pulls the start off: with
a portrait camera among three upright ones on a 90 deg arc the plain least-squares answer is
18-45 deg off, and Tukey-weighted IRLS from it ends more than 10 deg off for 67 of 100 such rigs.
``s`` is estimated from the cameras that fit (inliers), with a prior of
:data:`ROLL_PRIOR_DEG` worth three cameras, kept at 2.5 deg or more (a few degrees of roll is
what real rigs have: CMU Panoptic's 31 cameras 2.7 deg rms, 5.4 at most).

**Knowing when it does not know.** The uncertainty is the largest angle from the estimate to a
direction whose cost is within :data:`REGION_DELTA` (4.6, the 99 % level of a chi-square with two
degrees of freedom, halved) of the minimum. Above :data:`AMBIGUOUS_DEG` the estimate is
*ambiguous*, which is what the cameras' geometry gives when it does not fix up: one camera
(its pitch is unknown), cameras of one orientation (parallel x axes: up is only known to lie on
an arc of their common y-z plane), cameras that disagree (two rolled against two upright).
Cameras that look straight down with different yaws do fix it: their x axes span the horizontal
plane and their viewing directions give the sign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Sequence, Tuple

import numpy as np

from .camera import Camera

PITCH_RANGE = (-30.0, 100.0)  # deg below the horizon a camera may look: a little up to straight down
# (and 10 deg past it: a ceiling camera's image-up is horizontal, any in-plane turn of it is upright)
ROLL_PRIOR_DEG = 3.0  # the cameras' roll scale before the cameras say otherwise
ROLL_PRIOR_WEIGHT = 3.0  # ... worth this many cameras
ROLL_BOUNDS_DEG = (2.5, 8.0)  # the estimated roll scale is kept within these (a few cameras that
# happen to agree closely do not make the estimate overconfident)
OUTLIER_SIGMAS = 4.0  # a camera further than this many roll scales from the estimate is an outlier
REGION_DELTA = 4.6  # cost above the minimum that bounds the uncertainty region (chi2_2 99 % / 2)
AMBIGUOUS_DEG = 10.0  # an estimate less certain than this is ambiguous
GRID_SIZE = 20000  # directions of the global search
PARALLEL_DEG = 10.0  # inlier x axes all within this of each other are "parallel"


@dataclass(frozen=True)
class UpEstimate:
    """The estimated up direction and how far it can be trusted.

    Attributes:
        up: (3,) unit vector in the cameras' world (the best guess, also when ambiguous).
        uncertainty_deg: the largest angle to a direction the cameras allow about as well.
        ambiguous: the cameras do not determine up (uncertainty over :data:`AMBIGUOUS_DEG`).
        reason: why it is ambiguous ("" otherwise).
        outliers: names of the cameras that do not fit the estimate (rolled, upside down ...).
        roll_deg: the roll scale used (deg).
    """

    up: np.ndarray
    uncertainty_deg: float
    ambiguous: bool
    reason: str = ""
    outliers: Tuple[str, ...] = field(default_factory=tuple)
    roll_deg: float = ROLL_PRIOR_DEG

    def describe(self) -> str:
        """One line: the estimate, its uncertainty, outliers, and why it is ambiguous."""
        up = np.round(self.up, 3).tolist()
        text = f"up {up} +- {self.uncertainty_deg:.1f} deg"
        if self.outliers:
            text += f" (cameras that do not fit: {', '.join(self.outliers)})"
        if self.ambiguous:
            text += f": ambiguous, {self.reason}"
        return text


@lru_cache(maxsize=1)
def sphere_grid(n: int = GRID_SIZE) -> np.ndarray:
    """(n, 3) nearly uniform unit vectors (a Fibonacci sphere)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def arc_distances(R: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Angles (N, V) in radians from directions U (N, 3) to each camera's up arc (R: (V, 3, 3))."""
    lo, hi = (math.radians(p) for p in PITCH_RANGE)
    V = len(R)
    Uc = (U @ R.reshape(3 * V, 3).T).reshape(len(U), V, 3)  # the directions in each camera's frame
    a, w1, w2 = Uc[..., 0], -Uc[..., 1], -Uc[..., 2]  # (w1, w2) = (cos, sin) of the pitch, scaled
    # the pitch lies in [lo, hi] (an arc under 180 deg): (w1, w2) is left of lo's and right of hi's
    inside = (math.cos(lo) * w2 - math.sin(lo) * w1 >= 0) & (math.cos(hi) * w2 - math.sin(hi) * w1 <= 0)
    off_circle = np.arcsin(np.minimum(np.abs(a), 1.0))
    to_end = np.maximum(w1 * math.cos(lo) + w2 * math.sin(lo), w1 * math.cos(hi) + w2 * math.sin(hi))
    return np.where(inside, off_circle, np.arccos(np.clip(to_end, -1.0, 1.0)))


def robust_cost(d: np.ndarray, sigma: float) -> np.ndarray:
    """(N,) truncated quadratic cost of (N, V) distances with roll scale ``sigma`` (radians)."""
    return np.minimum(0.5 * (d / sigma) ** 2, 0.5 * OUTLIER_SIGMAS**2).sum(-1)


def _patch(u: np.ndarray, half_deg: float, steps: int) -> np.ndarray:
    """(steps^2, 3) directions on a square of the tangent plane at ``u`` (half width in deg)."""
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    t = np.tan(np.radians(np.linspace(-half_deg, half_deg, steps)))
    a, b = np.meshgrid(t, t)
    P = u + a.reshape(-1, 1) * e1 + b.reshape(-1, 1) * e2
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def _minimise(R: np.ndarray, d_grid: np.ndarray, sigma: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(best direction (3,), the searched directions (M, 3), their costs (M,)); ``d_grid``: the
    (N, V) distances of the sphere grid's directions."""
    grid = sphere_grid()
    cost = robust_cost(d_grid, sigma)
    best = grid[int(np.argmin(cost))]
    points, costs = [grid], [cost]
    for half in (4.0, 0.4):  # the coarse grid's spacing is 1.4 deg
        patch = _patch(best, half, 41)
        c = robust_cost(arc_distances(R, patch), sigma)
        best = patch[int(np.argmin(c))]
        points.append(patch)
        costs.append(c)
    return best, np.concatenate(points), np.concatenate(costs)


def _refine(R: np.ndarray, best: np.ndarray, sigma: float) -> np.ndarray:
    """The least-squares direction perpendicular to the inliers' x axes (their smallest right
    singular vector, exact for cameras without roll) when it is at least as good as ``best``
    (the grid's answer, to 0.02 deg): the grids find the basin, this the bottom of it."""
    d = arc_distances(R, best[None])[0]
    x = R[d < OUTLIER_SIGMAS * sigma, 0]  # (n, 3) the inliers' x axes
    if len(x) < 2:
        return best
    u = np.linalg.svd(x)[2][-1]
    u = u if float(u @ best) >= 0 else -u
    cost = robust_cost(arc_distances(R, np.stack([best, u])), sigma)
    return u if float(np.degrees(np.arccos(min(1.0, float(u @ best))))) < 1.0 and cost[1] <= cost[0] + 1e-9 else best


def _roll_scale(d: np.ndarray, sigma: float, prior: float) -> float:
    """The roll scale (radians) from the distances (V,) of the cameras within 4 ``sigma``, with
    the prior worth :data:`ROLL_PRIOR_WEIGHT` cameras (two degrees of freedom are fitted)."""
    inlier = d < OUTLIER_SIGMAS * sigma
    n = float(inlier.sum())
    var = (float((d[inlier] ** 2).sum()) + ROLL_PRIOR_WEIGHT * prior**2) / max(1.0, n + ROLL_PRIOR_WEIGHT - 2.0)
    return float(np.clip(math.sqrt(var), *np.radians(ROLL_BOUNDS_DEG)))


def angle_degrees(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (degrees) between unit vectors: ``a`` (..., 3) against ``b`` (3,)."""
    return np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0)))


def up_estimate(cameras: Sequence[Camera]) -> UpEstimate:
    """The up direction of ``cameras``' world with its uncertainty (see the module docstring)."""
    if not cameras:
        raise ValueError("estimate_up: no cameras")
    R = np.stack([c.R for c in cameras])  # (V, 3, 3)
    prior = math.radians(ROLL_PRIOR_DEG)
    sigma = prior
    d_grid = arc_distances(R, sphere_grid())  # (N, V)
    best, points, costs = _minimise(R, d_grid, sigma)
    for _ in range(3):  # the roll scale from the inliers, then the estimate again
        new = _roll_scale(arc_distances(R, best[None])[0], sigma, prior)
        if abs(new - sigma) < 0.02 * sigma:
            break
        sigma = new
        best, points, costs = _minimise(R, d_grid, sigma)
    best = _refine(R, best, sigma)
    d = arc_distances(R, best[None])[0]
    inlier = d < OUTLIER_SIGMAS * sigma
    best_cost = float(robust_cost(d[None], sigma)[0])
    region = points[costs <= best_cost + REGION_DELTA]
    spacing = math.degrees(math.sqrt(4.0 * math.pi / GRID_SIZE))
    uncertainty = float(angle_degrees(region, best).max()) if len(region) else 0.0
    uncertainty = max(uncertainty, 0.1) + (0.5 * spacing if uncertainty > 4.0 else 0.0)
    ambiguous = uncertainty > AMBIGUOUS_DEG
    outliers = tuple(c.name for c, ok in zip(cameras, inlier) if not ok)
    reason = _reason(cameras, inlier, region, best) if ambiguous else ""
    return UpEstimate(best, min(uncertainty, 180.0), ambiguous, reason, outliers, math.degrees(sigma))


def _reason(cameras: Sequence[Camera], inlier: np.ndarray, region: np.ndarray, best: np.ndarray) -> str:
    """Why the cameras leave up open, in words."""
    if len(cameras) == 1:
        return (
            "a single camera: up lies somewhere between its image-up and its reversed viewing "
            "direction, depending on its unknown pitch"
        )
    x = np.stack([c.R[0] for c, ok in zip(cameras, inlier) if ok] or [cameras[0].R[0]])
    x = x * np.sign(x @ x[0])[:, None]  # x and -x are the same constraint
    mean = x.mean(0) / np.linalg.norm(x.mean(0))
    if float(angle_degrees(x, mean).max()) < PARALLEL_DEG:
        return (
            "the cameras are (nearly) parallel: their x axes agree, so up is only known to lie in the "
            "plane perpendicular to them, somewhere between their image-up and their viewing directions"
        )
    if float(angle_degrees(region, best).max()) > 90.0:
        return "the cameras disagree on which way is up (some look rolled or upside down against the others)"
    return "the cameras' orientations disagree or leave up poorly determined"
