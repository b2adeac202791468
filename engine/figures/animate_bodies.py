"""The 3-D frames of `cdyn animate` for a result with rigid bodies (mplot3d).

Each body is drawn at every frame from its frame's origin (its position coordinates, its
fixed point or its given position: :class:`~cdyn.engine.spec.body_scene.BodyScene`) and
its quaternion (the columns ``<b>_p0..p3`` of q, which are ``bodies/<b>/quaternion``): its
axes triad (body x, y, z in red, green, blue), the shape of its ``draw`` key (a box, a
disk or a sphere's great circles, shaded polygons), the path of its centre of mass when
that moves; fixed points are black squares, joints black dots, and a ground plane z = 0
is drawn when the drawing stays on or above it (a coin, a ball on a table). The axes
are equal-aspect and fixed over the movie (a cube holding every drawn vertex at every
frame). Quaternions between samples are interpolated linearly and normalised.
"""

from __future__ import annotations

import numpy as np

from cdyn.engine.figures import body_geometry as geo
from cdyn.engine.figures._common import new_figure
from cdyn.engine.spec.body_scene import BodyScene

#: The colours of the body axes x, y, z.
AXIS_COLOURS = ("red", "green", "blue")
#: Margin around the drawing's bounding cube, as a fraction of its side.
MARGIN = 0.08
#: The ground plane z = 0 is drawn when the lowest drawn vertex is within this fraction
#: of the cube's side of it, above or (a rim's thickness) below.
GROUND_NEAR = 0.1
GROUND_BELOW = 0.03
#: Direction of the light the faces are shaded by (unit; from above, the viewer's side).
LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
#: The view: elevation and azimuth in degrees (mplot3d's default azimuth).
ELEVATION, AZIMUTH = 22.0, -60.0
#: A centre of mass whose path spans less than this fraction of the cube draws none.
STILL = 1e-6


class BodyFrames:
    """The 3-D drawing of a body result, one frame at a time.

    Parameters
    ----------
    scene : BodyScene
    t : ndarray, shape (N,)
    q : ndarray, shape (N, n)
    names : list of str
        The coordinates (the columns of q).
    times : ndarray, shape (F,)
        The frames' times.
    size : (int, int)
        Frame size in pixels.
    dpi : int
    title : str
    stamp : callable
        Time -> the frame's time-stamp text.
    """

    def __init__(self, scene: BodyScene, t, q, names, times, size, dpi: int, title: str,
                 stamp):
        self.scene, self.times, self.stamp = scene, np.asarray(times, dtype=float), stamp
        bodies = scene.bodies
        origins = scene.origins(np.asarray(t, dtype=float), np.asarray(q, dtype=float),
                                list(names))
        flat = origins.reshape(len(t), -1)
        self.origins = np.column_stack(
            [np.interp(self.times, t, flat[:, k]) for k in range(flat.shape[1])]
        ).reshape(len(self.times), len(bodies), 3)
        columns = [[list(names).index(f"{b.name}_p{k}") for k in range(4)] for b in bodies]
        p = np.stack([np.column_stack([np.interp(self.times, t, q[:, c]) for c in cols])
                      for cols in columns], axis=1)          # (F, B, 4)
        self.R = geo.rotations(p)                               # (F, B, 3, 3)
        self.lengths = [geo.triad_length(b.drawing, b.centre_of_mass, b.gyration)
                        for b in bodies]
        self.com = self.origins + np.einsum("fbij,bj->fbi", self.R, np.array(
            [b.centre_of_mass for b in bodies], dtype=float).reshape(len(bodies), 3))
        #: drawn over the bodies in each frame (:class:`.body_contact.BodyContact`)
        self.overlays: list = []
        self._figure(size, dpi, title)

    # -- geometry ------------------------------------------------------------------
    def faces(self, k: int, b: int) -> np.ndarray:
        """Body ``b``'s polygons at frame ``k``, shape (F, V, 3)."""
        body = self.scene.bodies[b]
        return geo.faces(body.drawing, body.centre_of_mass, self.origins[k, b],
                         self.R[k, b])

    def tips(self, k: int, b: int) -> np.ndarray:
        """Body ``b``'s axis tips at frame ``k``, shape (3, 3) (row j: axis j)."""
        return geo.triad(self.origins[k, b], self.R[k, b], self.lengths[b])

    def joint_points(self, k: int) -> np.ndarray:
        """The joints' points at frame ``k``, shape (J, 3)."""
        index = {b.name: i for i, b in enumerate(self.scene.bodies)}
        out = [self.origins[k, index[j.body]] + self.R[k, index[j.body]] @ np.array(j.at)
               for j in self.scene.joints if j.body in index]
        return np.array(out).reshape(-1, 3)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest drawn x, y, z over every frame."""
        pts = [self.origins.reshape(-1, 3), self.com.reshape(-1, 3)]
        for k in range(len(self.times)):
            for b in range(len(self.scene.bodies)):
                pts.append(self.tips(k, b))
                pts.append(self.faces(k, b).reshape(-1, 3))
        allpts = np.concatenate(pts)
        return np.nanmin(allpts, axis=0), np.nanmax(allpts, axis=0)

    # -- the figure ----------------------------------------------------------------
    def _figure(self, size, dpi: int, title: str) -> None:
        from matplotlib.colors import to_rgba
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        fig = new_figure((size[0] / dpi, size[1] / dpi), dpi=dpi)
        ax = fig.add_subplot(projection="3d")
        self.fig, self.ax = fig, ax
        lo, hi = self._bounds()
        centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-9)
        half *= 1 + 2 * MARGIN
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=ELEVATION, azim=AZIMUTH)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
        ax.set_title(title, fontsize=11)
        side = 2 * half
        if -GROUND_BELOW * side <= lo[2] <= GROUND_NEAR * side:
            x0, x1 = centre[0] - half, centre[0] + half
            y0, y1 = centre[1] - half, centre[1] + half
            ax.add_collection3d(Poly3DCollection(
                [[(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)]],
                facecolor=(0.55, 0.5, 0.4, 0.4), edgecolor="0.35", linewidths=0.8))
        fixed = np.array([self.origins[0, b] for b, body in enumerate(self.scene.bodies)
                          if body.fixed]).reshape(-1, 3)
        if len(fixed):
            ax.scatter(fixed[:, 0], fixed[:, 1], fixed[:, 2], marker="s", s=40,
                       color="0.1", depthshade=False)
        self.polys, self.axes_lines, self.paths, self.base = [], [], [], []
        for b, body in enumerate(self.scene.bodies):
            poly = Poly3DCollection(self.faces(0, b), animated=True, linewidths=0.4,
                                    edgecolor=(0, 0, 0, 0.5))
            self.base.append(np.array(to_rgba(f"C{b}")))
            ax.add_collection3d(poly)
            self.polys.append(poly)
            self.axes_lines.append([ax.plot([], [], [], "-", color=c, lw=2.0,
                                            animated=True)[0] for c in AXIS_COLOURS])
            moving = float(np.max(np.ptp(self.com[:, b], axis=0))) > STILL * side
            self.paths.append(ax.plot([], [], [], "-", lw=1.0, color=f"C{b}", alpha=0.8,
                                      animated=True, label=f"{body.name}: centre of mass"
                                      )[0] if moving else None)
        self.joints = ax.plot([], [], [], "o", color="0.1", ms=5, animated=True)[0]
        self.text = ax.text2D(0.02, 0.97, "", transform=ax.transAxes, va="top",
                              fontsize=10, family="monospace", animated=True)
        if any(p is not None for p in self.paths):
            ax.legend(loc="upper right", fontsize=8)
        fig.canvas.draw()
        self.background = fig.canvas.copy_from_bbox(fig.bbox)

    def render(self, k: int) -> np.ndarray:
        """Frame ``k`` as RGBA pixels, shape (height, width, 4)."""
        canvas, ax = self.fig.canvas, self.ax
        canvas.restore_region(self.background)
        order = []
        for b, poly in enumerate(self.polys):
            verts = self.faces(k, b)
            poly.set_verts(list(verts))
            shade = geo.shading(verts, LIGHT)
            colour = np.tile(self.base[b], (len(verts), 1))
            colour[:, :3] *= shade[:, None]
            colour[:, 3] = 0.75
            poly.set_facecolor(colour)
            # Far bodies first, as mplot3d orders collections (its depth key).
            order.append((poly.do_3d_projection(), b))
        for _, b in sorted(order, reverse=True):
            path = self.paths[b]
            if path is not None:
                past = self.com[:k + 1, b]
                path.set_data_3d(past[:, 0], past[:, 1], past[:, 2])
                ax.draw_artist(path)
            ax.draw_artist(self.polys[b])
            o, tips = self.origins[k, b], self.tips(k, b)
            for line, tip in zip(self.axes_lines[b], tips, strict=True):
                line.set_data_3d([o[0], tip[0]], [o[1], tip[1]], [o[2], tip[2]])
                ax.draw_artist(line)
        for overlay in self.overlays:
            overlay.draw(k)
        joints = self.joint_points(k)
        self.joints.set_data_3d(joints[:, 0], joints[:, 1], joints[:, 2])
        ax.draw_artist(self.joints)
        self.text.set_text(self.stamp(self.times[k]))
        ax.draw_artist(self.text)
        return np.asarray(canvas.buffer_rgba())

    def project(self, point) -> tuple[float, float]:
        """The pixel (column, row from the top) a world point is drawn at."""
        from mpl_toolkits.mplot3d import proj3d

        x, y, _ = proj3d.proj_transform(*np.asarray(point, dtype=float), self.ax.get_proj())
        px, py = self.ax.transData.transform((x, y))
        return float(px), float(self.fig.bbox.height - py)

    def close(self) -> None:
        import matplotlib.pyplot as plt

        plt.close(self.fig)
