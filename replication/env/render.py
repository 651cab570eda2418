"""Pictures of a world: a 600x600 RGB frame as a numpy array, and episodes as GIF or MP4.

Colours follow the paper's figures (MPE's palette): defenders red, the commander dark red,
attackers blue, deceivers green, targets dark blue dots, the obstacle black, forests light green.
The view is fixed on [-extent, extent]^2 so frames of one episode line up.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

from replication.provenance import atomic_write_bytes

from .world import snapshot

COLOURS = {
    "commander": (0.60, 0.12, 0.12),
    "guardian": (0.95, 0.40, 0.40),
    "attacker": (0.25, 0.35, 0.90),
    "deceiver": (0.15, 0.65, 0.20),
    "target": (0.15, 0.15, 0.65),
    "obstacle": (0.10, 0.10, 0.10),
    "forest": (0.60, 0.90, 0.60),
}
FRAME_SECONDS = 0.1  # one environment step (dt)


def _disc(img: np.ndarray, cx: float, cy: float, r: float, colour, alpha: float = 1.0, edge=True) -> None:
    h, w, _ = img.shape
    x0, x1 = max(int(cx - r - 2), 0), min(int(cx + r + 3), w)
    y0, y1 = max(int(cy - r - 2), 0), min(int(cy + r + 3), h)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d = np.sqrt((xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2)
    inside = np.clip(r - d + 0.5, 0.0, 1.0)[..., None] * alpha  # anti-aliased coverage
    patch = img[y0:y1, x0:x1]
    patch[:] = patch * (1 - inside) + np.asarray(colour) * inside
    if edge:
        ring = (np.clip(1.0 - np.abs(d - r), 0.0, 1.0) * 0.8)[..., None]
        patch[:] = patch * (1 - ring)


def draw_frame(landmarks, agents, size: int = 600, extent: float = 1.3) -> np.ndarray:
    """RGB frame (size, size, 3) uint8 of a world given as ``snapshot`` gives it (y axis points up)."""
    img = np.ones((size, size, 3))
    scale = size / (2 * extent)

    def px(p):
        return (p[0] + extent) * scale, (extent - p[1]) * scale

    for kind, p, r in landmarks:
        x, y = px(p)
        _disc(img, x, y, max(r * scale, 3.0), COLOURS[kind], alpha=0.8 if kind == "forest" else 1.0, edge=kind != "forest")
    for role, p, r in agents:
        x, y = px(p)
        _disc(img, x, y, r * scale, COLOURS[role])
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def render_frame(env, world: int = 0, size: int = 600, extent: float = 1.3) -> np.ndarray:
    """RGB frame (size, size, 3) uint8 of one world of a BattlefieldEnv (y axis points up)."""
    snap = snapshot(env, world)
    return draw_frame(snap["landmarks"], snap["agents"], size, extent)


def trajectory_frames(trajectory: dict, size: int = 600, extent: float = 1.3) -> list[np.ndarray]:
    """The frames of a recorded episode (one entry of ``test_trajectories.json``: its landmarks,
    agent roles and radii, and ``positions``, (steps + 1, N, 2) in world units)."""
    roles, radii = trajectory["roles"], trajectory["radii"]
    return [draw_frame(trajectory["landmarks"], [[r, p, a] for r, p, a in zip(roles, step, radii)], size, extent)
            for step in trajectory["positions"]]


def save_animation(frames: Iterable[np.ndarray], path: str | Path, seconds_per_frame: float = FRAME_SECONDS) -> Path:
    """Write frames as a GIF (by extension .gif) or an MP4 (.mp4, through imageio-ffmpeg). Encoded in
    memory, then written beside ``path`` and renamed: a failed write (a full disk) leaves no
    partial file."""
    import imageio.v3 as iio


    path = Path(path)
    frames = np.stack(list(frames))
    if path.suffix == ".gif":
        data = iio.imwrite("<bytes>", frames, extension=".gif", duration=int(round(seconds_per_frame * 1000)), loop=0)
    elif path.suffix == ".mp4":
        data = iio.imwrite("<bytes>", frames, extension=".mp4", plugin="FFMPEG", fps=1.0 / seconds_per_frame,
                           codec="libx264", macro_block_size=8)
    else:
        raise ValueError(f"animation path must end in .gif or .mp4, got {path.name!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, data)
    return path

