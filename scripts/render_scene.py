"""The mission as the log shows it: the scene's shapes (/scene) at the poses /tf gives them,
at the start (faint) and at the grasp, drawn with matplotlib from a Foxglove log alone.

    .venv/bin/python scripts/render_scene.py LOG.mcap OUT.png
"""

from __future__ import annotations

import sys
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from mpl_toolkits.mplot3d.art3d import Poly3DCollection


def matrix(position, orientation):
    """The 4x4 pose of a protobuf position and quaternion (x, y, z, w)."""
    x, y, z, w = orientation.x, orientation.y, orientation.z, orientation.w
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, [position.x, position.y, position.z]
    return m


def box(size, n=1):
    """The faces of a box of edges `size` centred on its origin."""
    sx, sy, sz = np.asarray(size) / 2
    c = np.array([[a, b, d] for a in (-sx, sx) for b in (-sy, sy) for d in (-sz, sz)])
    faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [c[list(f)] for f in faces]


def cylinder(size, sides=16):
    """The side faces and caps of a cylinder along z, diameter size.x, length size.z."""
    r, h = size[0] / 2, size[2] / 2
    a = np.linspace(0, 2 * np.pi, sides + 1)
    ring = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    faces = [
        np.array([[*ring[i], -h], [*ring[i + 1], -h], [*ring[i + 1], h], [*ring[i], h]])
        for i in range(sides)
    ]
    faces += [np.array([[*p, z] for p in ring]) for z in (-h, h)]
    return faces


def read(path):
    """The scene's entities and every /tf message: (time, {frame: 4x4})."""
    frames = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=["/scene", "/tf"]):
            if channel.topic == "/scene":
                entities = list(decoded.entities)
            else:
                poses = {
                    t.child_frame_id: matrix(t.translation, t.rotation) for t in decoded.transforms
                }
                frames.append((message.log_time / 1e9, poses))
    return entities, frames


def floor(ax, centre, half):
    """The seafloor under the mission: a square of side 2 half at z = 0."""
    x0, x1, y0, y1 = centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half
    square = [np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]])]
    ax.add_collection3d(Poly3DCollection(square, facecolor=(0.76, 0.7, 0.5), alpha=0.35, zorder=0))


def draw(ax, entities, poses, alpha):
    for e in entities:
        if e.frame_id not in poses:
            continue
        world = poses[e.frame_id]
        shapes = [(c, box) for c in e.cubes] + [(c, cylinder) for c in e.cylinders]
        for shape, faces in shapes:
            size = np.array([shape.size.x, shape.size.y, shape.size.z])
            at = world @ matrix(shape.pose.position, shape.pose.orientation)
            polygons = [(at[:3, :3] @ f.T).T + at[:3, 3] for f in faces(size)]
            color = (shape.color.r, shape.color.g, shape.color.b)
            a = alpha * shape.color.a
            ax.add_collection3d(
                Poly3DCollection(
                    polygons, facecolor=color, edgecolor=(0, 0, 0, 0.15 * alpha), alpha=a
                )
            )


def main():
    entities, frames = read(sys.argv[1])
    start = frames[0][1]
    # the grasp: the last frame (the run stops once the hand has held the grasp pose)
    grasp = frames[-1]
    fig = plt.figure(figsize=(8, 5), dpi=120)
    ax = fig.add_subplot(projection="3d")
    path = np.array([p["vehicle"][:3, 3] for _, p in frames])
    centre = (path[0] + path[-1]) / 2
    floor(ax, centre, 2.5)
    shown = [e for e in entities if e.frame_id != "seafloor"]
    draw(ax, shown, start, 0.18)
    draw(ax, shown, grasp[1], 1.0)
    ax.plot(path[:, 0], path[:, 1], path[:, 2], color="tab:blue", lw=1.2, label="vehicle path")
    ax.set_xlim(centre[0] - 2.5, centre[0] + 2.5)
    ax.set_ylim(centre[1] - 2.5, centre[1] + 2.5)
    ax.set_zlim(0, 3.0)
    ax.set_box_aspect((5, 5, 3))
    ax.view_init(elev=22, azim=-62)
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"trident: the start (faint) and the grasp at t = {grasp[0]:.1f} s, from the log")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(sys.argv[2])


if __name__ == "__main__":
    with warnings.catch_warnings():
        # mplot3d's autoscaling of its empty data limits overflows; the limits are set in main
        warnings.simplefilter("ignore", RuntimeWarning)
        main()
