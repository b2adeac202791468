"""The geometry of drawn rigid bodies (numpy): rotations, triads, boxes, disks, spheres.

Every function takes a body's pose, its frame's origin o (world, shape (3,)) and rotation
R (body frame -> world, shape (3, 3), column j the body axis j), and returns world
coordinates. R comes from the unit quaternion p = (p0, p1, p2, p3), scalar first, by the
formula of :func:`cdyn.engine.spec.rigid_body.rotation_matrix` (the model's), applied to
p / |p|.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.spec.body_drawing import BodyDrawing

#: Vertices of a drawn circle (a disk's rim, a sphere's great circles): 32 make it round
#: at any frame size cdyn draws.
CIRCLE_SEGMENTS = 32
#: The box's 6 faces as indices into its corners (corner k has the signs of the bits of
#: k: bit 0 for x, bit 1 for y, bit 2 for z), each face's corners in order around it.
BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4),
             (1, 3, 7, 5))


def rotations(p: np.ndarray) -> np.ndarray:
    """R(p / |p|) of each quaternion.

    Parameters
    ----------
    p : ndarray, shape (..., 4)
        Scalar first.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    p = np.asarray(p, dtype=float)
    p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    p0, p1, p2, p3 = (p[..., k] for k in range(4))
    rows = [[p0**2 + p1**2 - p2**2 - p3**2, 2 * (p1 * p2 - p0 * p3), 2 * (p1 * p3 + p0 * p2)],
            [2 * (p1 * p2 + p0 * p3), p0**2 - p1**2 + p2**2 - p3**2, 2 * (p2 * p3 - p0 * p1)],
            [2 * (p1 * p3 - p0 * p2), 2 * (p2 * p3 + p0 * p1), p0**2 - p1**2 - p2**2 + p3**2]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def shape_centre(drawing: BodyDrawing, centre_of_mass) -> np.ndarray:
    """The shape's centre in the body frame: its `at`, else the centre of mass."""
    return np.asarray(drawing.at if drawing.at is not None else centre_of_mass, dtype=float)


def triad_length(drawing: BodyDrawing, centre_of_mass, gyration: float) -> float:
    """The drawn axes' length: `axes`, else reaching past the shape (its centre's
    distance from the origin plus 1.25 of its half extent), else past the centre of mass
    by the radius of gyration."""
    if drawing.axes is not None:
        return float(drawing.axes)
    centre = float(np.linalg.norm(shape_centre(drawing, centre_of_mass)))
    half = drawing.half_extent()
    return centre + (1.25 * half if half is not None else gyration)


def triad(o: np.ndarray, R: np.ndarray, length: float) -> np.ndarray:
    """The tips o + length * R e_j of the body axes x, y, z: shape (3, 3), row j."""
    return o[None, :] + length * R.T


def faces(drawing: BodyDrawing, centre_of_mass, o: np.ndarray, R: np.ndarray
          ) -> np.ndarray:
    """The shape's polygons in the world frame.

    Returns
    -------
    ndarray, shape (F, V, 3)
        A box: its 6 faces (V = 4); a disk: its two faces, then its side as
        :data:`CIRCLE_SEGMENTS` quads (V = :data:`CIRCLE_SEGMENTS`, the quads' corners
        repeated to that length); a sphere: its three great circles in the body planes
        yz, zx, xy; no shape: shape (0, 1, 3).
    """
    c = shape_centre(drawing, centre_of_mass)
    if drawing.shape == "box":
        signs = np.array([[(k >> j) & 1 for j in range(3)] for k in range(8)]) - 0.5
        corners = c + signs * np.asarray(drawing.size)
        body = corners[np.array(BOX_FACES)]
    elif drawing.shape == "disk":
        body = _disk(c, drawing.size[0], drawing.size[1])
    elif drawing.shape == "sphere":
        ring = _circle(drawing.size[0])
        body = np.stack([c + ring[:, [2, 0, 1]], c + ring[:, [1, 2, 0]], c + ring])
    else:
        return np.zeros((0, 1, 3))
    return o + body @ R.T


def _circle(radius: float) -> np.ndarray:
    """(K, 3): a circle of ``radius`` about the origin in the xy plane."""
    a = np.linspace(0, 2 * np.pi, CIRCLE_SEGMENTS, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)])


def _disk(c: np.ndarray, radius: float, thickness: float) -> np.ndarray:
    """A cylinder along body z: the faces at z = +-thickness / 2 and the side quads, each
    polygon padded to CIRCLE_SEGMENTS vertices (one array for all)."""
    ring = _circle(radius)
    half = np.array([0.0, 0.0, thickness / 2])
    top, bottom = c + ring + half, c + ring - half
    if thickness == 0:
        return top[None]
    K = CIRCLE_SEGMENTS
    quads = np.stack([np.stack([top[k], top[(k + 1) % K], bottom[(k + 1) % K], bottom[k]])
                      for k in range(K)])
    padded = np.concatenate([quads, np.repeat(quads[:, -1:], K - 4, axis=1)], axis=1)
    return np.concatenate([top[None], bottom[None], padded])


def shading(polygons: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Brightness in [0.45, 1] of each polygon: lit from ``light`` on either side
    (|n . light|, n the unit normal of its first three vertices).

    Parameters
    ----------
    polygons : ndarray, shape (F, V, 3)
    light : ndarray, shape (3,), unit

    Returns
    -------
    ndarray, shape (F,)
    """
    if not len(polygons):
        return np.zeros(0)
    n = np.cross(polygons[:, 1] - polygons[:, 0], polygons[:, 2] - polygons[:, 0])
    norm = np.linalg.norm(n, axis=1)
    cosine = np.abs(n @ light) / np.where(norm > 0, norm, 1.0)
    return 0.45 + 0.55 * np.where(norm > 0, cosine, 1.0)
