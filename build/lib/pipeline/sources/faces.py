"""Real face photographs for the synthetic heads (the ones scikit-image ships), as luminance.

A face detector must meet real faces, and fail where it really fails, so the heads carry real
photographs, recoloured to the person's skin tone by the scene: ``astronaut`` (cropped to the face)
and the 25x25 faces of ``lfw_subset``. Each bank entry is float32 luminance, mean 1 over the face.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from pipeline.sources.render import Texture

SIZE = 64


def _normalise(gray: np.ndarray) -> np.ndarray:
    g = cv2.resize(gray.astype(np.float32), (SIZE, SIZE), interpolation=cv2.INTER_CUBIC)
    centre = g[SIZE // 4: 3 * SIZE // 4, SIZE // 4: 3 * SIZE // 4]
    return np.clip(g / max(float(np.median(centre)), 1e-3), 0.15, 1.6).astype(np.float32)


@lru_cache(maxsize=1)
def face_bank() -> tuple[np.ndarray, ...]:
    from skimage import data  # imported here: only synthetic scenes need it

    astro = data.astronaut()
    # The face box a Haar cascade finds in this photo, widened to brows-to-chin proportions.
    crop = cv2.cvtColor(astro[58:172, 168:282], cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    faces = [_normalise(crop)]
    lfw = data.lfw_subset()
    # The first 100 of lfw_subset are faces (the rest are non-faces); take a spread of them.
    faces += [_normalise(lfw[i]) for i in range(0, 100, 7)]
    return tuple(faces)


def face_texture(face: np.ndarray, skin_rgb: np.ndarray, hair_rgb: np.ndarray) -> Texture:
    """A head texture: the photograph on the front, hair on top and at the back."""

    def texture(local: np.ndarray, colour: np.ndarray) -> np.ndarray:
        x, y, z = local[:, 0], local[:, 1], local[:, 2]
        out = np.broadcast_to(skin_rgb, local.shape).copy()
        # Face rectangle on the front of the unit sphere: x in [-0.72, 0.72], z in [-0.85, 0.55].
        col = np.clip(((x + 0.72) / 1.44 * (SIZE - 1)).astype(int), 0, SIZE - 1)
        row = np.clip(((0.55 - z) / 1.40 * (SIZE - 1)).astype(int), 0, SIZE - 1)
        on_face = (y < -0.25) & (np.abs(x) < 0.72) & (z > -0.85) & (z < 0.55)
        shade = face[row[on_face], col[on_face]]
        out[on_face] = skin_rgb * shade[:, None]
        hair = (z > 0.55) | ((y > -0.1) & (z > -0.3))
        out[hair] = hair_rgb
        return out

    return texture
