"""Drawing the grasp world: PIL for ``rgb_array`` frames, pygame (optional,
imported lazily) to show them in a window for ``human``.

The frame shows the object, the fingers, every finger's commanded force as an
arrow to scale, the friction cone at each contact as a wedge coloured from
green (sticking with slack) to red (at the point of slipping), grey where the
contact has separated, and the disturbance as a black arrow at the centre.
"""

from __future__ import annotations

import math

import numpy as np

SIZE = 480  # frame side [px]
PIXELS_PER_M = 3000.0
FORCE_LENGTH = 0.02  # arrow length per newton [m]


def _ratio_color(r: float) -> tuple[int, int, int]:
    if not np.isfinite(r):
        return (170, 170, 170)
    r = min(max(r, 0.0), 1.0)
    return (int(60 + 195 * r), int(200 - 150 * r), 60)


class Renderer:
    def __init__(self, world, max_force: float, fps: int):
        self.world, self.max_force, self.fps = world, max_force, fps
        self._window = None
        self._clock = None

    def _px(self, p) -> tuple[float, float]:
        return (SIZE / 2 + p[0] * PIXELS_PER_M, SIZE / 2 - p[1] * PIXELS_PER_M)

    def _arrow(self, draw, start, vec, color, width=3):
        end = (start[0] + vec[0], start[1] + vec[1])
        draw.line([self._px(start), self._px(end)], fill=color, width=width)
        length = math.hypot(*vec)
        if length > 1e-6:
            ux, uy = vec[0] / length, vec[1] / length
            h = min(0.004, 0.4 * length)
            left = (end[0] - h * ux - 0.5 * h * uy, end[1] - h * uy + 0.5 * h * ux)
            right = (end[0] - h * ux + 0.5 * h * uy, end[1] - h * uy - 0.5 * h * ux)
            draw.polygon([self._px(end), self._px(left), self._px(right)], fill=color)

    def draw(self, forces, wrench, mu_ratio) -> np.ndarray:
        from PIL import Image, ImageDraw

        w = self.world
        img = Image.new("RGB", (SIZE, SIZE), (250, 250, 247))
        draw = ImageDraw.Draw(img)
        pos = np.asarray(w.body.position)
        c, s = math.cos(w.body.angle), math.sin(w.body.angle)
        R = np.array([[c, -s], [s, c]])
        corners = [pos + R @ p for p in w.outline]
        draw.polygon([self._px(p) for p in corners], fill=(205, 215, 235), outline=(60, 70, 110))
        cone = 0.03
        for i in range(w.n):
            cp = pos + R @ w.contact_points[i]
            n = R @ w.normals[i]
            half = math.atan(w.mu)
            base = math.atan2(-n[1], -n[0])  # wedge opens outwards, around the force's line
            pts = [self._px(cp)] + [
                self._px(cp + cone * np.array([math.cos(base + a), math.sin(base + a)]))
                for a in np.linspace(-half, half, 9)
            ]
            draw.polygon(pts, fill=_ratio_color(float(mu_ratio[i])) + (0,), outline=(90, 90, 90))
            finger = np.asarray(w.fingers[i].position)
            r = 0.004 * PIXELS_PER_M
            fx, fy = self._px(finger)
            draw.ellipse([fx - r, fy - r, fx + r, fy + r], fill=(80, 80, 80))
            self._arrow(
                draw, cp - n * (FORCE_LENGTH * forces[i]), n * (FORCE_LENGTH * forces[i]), (30, 90, 200)
            )
        self._arrow(draw, pos, np.asarray(wrench[:2]) * FORCE_LENGTH, (0, 0, 0), width=4)
        draw.text((8, 8), f"t = {w.time:5.2f} s   |F| = {math.hypot(*wrench[:2]):4.2f} N", fill=(0, 0, 0))
        return np.asarray(img, dtype=np.uint8)

    def show(self, frame: np.ndarray) -> None:
        try:
            import pygame
        except ImportError as exc:
            raise ImportError("render_mode='human' needs pygame: pip install 'graspgym[render]'") from exc
        if self._window is None:
            pygame.init()
            self._window = pygame.display.set_mode((SIZE, SIZE))
            pygame.display.set_caption(f"graspgym: {self.world.grasp.name}")
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        self._window.blit(pygame.surfarray.make_surface(frame.swapaxes(0, 1)), (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        if self._window is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._window = None
