"""The surface a candidate is on, floor off: a person's is as wide as a body, a ball on a stand's is not."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.skin.attach import BODY_WIDTH_M, Bodies, floor_plane

K = np.array([[525.0, 0.0, 320.0], [0.0, 525.0, 240.0], [0.0, 0.0, 1.0]])
CAMERA_HEIGHT_M = 0.9  # looking level: the floor is the plane y = +0.9 m, seen from 2 m on

# Fronto-parallel rectangles (z, x0, x1, y0, y1), camera frame, metres: a person 2.5 m away standing
# on the floor, an arm held out sideways, and a ball on a stand on the floor 2.1 m away.
TORSO = (2.5, -0.2, 0.2, -0.6, 0.1)
LEGS = [(2.5, -0.15, -0.05, 0.1, 0.9), (2.5, 0.05, 0.15, 0.1, 0.9)]
HEAD = (2.5, -0.08, 0.08, -0.82, -0.6)
ARM = (2.5, 0.2, 0.55, -0.4, -0.32)
HAND = (2.5, 0.55, 0.63, -0.42, -0.3)
BALL = (2.1, -0.6, -0.5, -0.2, -0.1)
STAND = (2.1, -0.57, -0.53, -0.1, 0.9)


def _depth(rects: list[tuple[float, float, float, float, float]], floor: bool = True) -> np.ndarray:
    """The depth image (mm) of the rectangles in front of a level floor."""
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    rx, ry = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    z = np.full(u.shape, np.inf)
    if floor:
        below = ry > 1e-3
        z[below] = np.minimum(z[below], CAMERA_HEIGHT_M / ry[below])
    for zr, x0, x1, y0, y1 in rects:
        inside = (rx * zr >= x0) & (rx * zr <= x1) & (ry * zr >= y0) & (ry * zr <= y1)
        z[inside] = np.minimum(z[inside], zr)
    z[z > 6.0] = 0.0
    return np.rint(z * 1000).astype(np.uint16)


def _points(depth_mm: np.ndarray, rect: tuple[float, float, float, float, float]) -> np.ndarray:
    """The depth image's points (every other pixel) on a rectangle, camera frame."""
    v, u = np.mgrid[0:480:2, 0:640:2]
    z = depth_mm[v, u].astype(np.float64) / 1000.0
    p = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=-1).reshape(-1, 3)
    zr, x0, x1, y0, y1 = rect
    on = ((np.abs(p[:, 2] - zr) < 0.01) & (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1))
    return p[on]


def test_a_hand_is_on_a_body_and_a_ball_on_a_stand_is_not_with_the_floor_off(monkeypatch: pytest.MonkeyPatch) -> None:
    d = _depth([TORSO, *LEGS, HEAD, ARM, HAND, BALL, STAND])
    bodies = Bodies(d, K)
    hand = bodies.width_m(_points(d, HAND))
    assert hand is not None and hand >= BODY_WIDTH_M and not bodies.apart(_points(d, HAND))
    ball = bodies.width_m(_points(d, BALL))
    assert ball is not None and ball < BODY_WIDTH_M and bodies.apart(_points(d, BALL))
    # With the floor left on, the stand joins a ball to the person through it (one held low, so that
    # the floor between them lies within the region looked at round it).
    low_ball, low_stand = (2.1, -0.6, -0.5, 0.2, 0.3), (2.1, -0.57, -0.53, 0.3, 0.9)
    d = _depth([TORSO, *LEGS, HEAD, ARM, HAND, low_ball, low_stand])
    assert Bodies(d, K).apart(_points(d, low_ball))
    monkeypatch.setattr("pipeline.skin.attach.floor_plane", lambda cen, samples: None)
    assert not Bodies(d, K).apart(_points(d, low_ball))


def test_the_floor_is_found_level_below_the_camera() -> None:
    d = _depth([TORSO, *LEGS, HEAD, BALL, STAND])
    v, u = np.mgrid[240:480:4, 0:640:4]
    z = d[v, u].astype(np.float64) / 1000.0
    ok = z > 0
    pts = np.stack([(u[ok] - K[0, 2]) * z[ok] / K[0, 0], (v[ok] - K[1, 2]) * z[ok] / K[1, 1], z[ok]], axis=1)
    # Planes through three of its points drawn at random (the floor is most of them).
    got = floor_plane(pts, pts[np.random.default_rng(0).integers(0, pts.shape[0], size=(48, 3))])
    assert got is not None
    normal, offset = got
    assert normal[1] < -0.99  # up is -y
    assert abs(float(normal @ np.array([0.3, CAMERA_HEIGHT_M, 3.0]) + offset)) < 0.02  # a floor point: height 0


def test_a_fist_held_in_front_of_the_body_is_on_it_across_the_wrist_it_hides() -> None:
    # A fist towards the camera hides its wrist and forearm: the body seen round it lies 15 cm behind.
    fist = (2.35, 0.05, 0.13, -0.35, -0.27)
    d = _depth([TORSO, *LEGS, HEAD, fist])
    assert not Bodies(d, K).apart(_points(d, fist))
    # The same fist-sized thing 45 cm in front, on its stand, is apart.
    ball, stand = (2.05, 0.05, 0.13, -0.35, -0.27), (2.05, 0.07, 0.11, -0.27, 0.9)
    d = _depth([TORSO, *LEGS, HEAD, ball, stand])
    assert Bodies(d, K).apart(_points(d, ball))


def test_with_no_depth_nothing_is_judged() -> None:
    d = np.zeros((480, 640), np.uint16)
    bodies = Bodies(d, K)
    assert bodies.width_m(np.array([[0.0, 0.0, 1.0]])) is None
    assert not bodies.apart(np.array([[0.0, 0.0, 1.0]]))


def test_a_person_half_hidden_behind_a_box_is_not_judged_narrow() -> None:
    # Suite seed 0 episode 96: the person behind a box on a stand, a fist in front of the face; what
    # shows of the body beside the box is narrower than a body, but only because the box hides it.
    box, stand = (1.9, -0.12, 0.35, -0.6, -0.1), (1.9, 0.05, 0.15, -0.1, 0.9)
    fist = (2.35, -0.06, 0.02, -0.8, -0.72)
    d = _depth([TORSO, *LEGS, HEAD, fist, box, stand])
    bodies = Bodies(d, K)
    assert bodies.width_m(_points(d, fist)) is None  # hidden in part: its width unknown
    assert not bodies.apart(_points(d, fist))


def test_the_floor_is_found_where_it_shows_in_a_sixth_of_the_image() -> None:
    # A wall 3 m away fills the view down to the floor's last 80 rows: three cells drawn from the whole
    # image are all on the floor once in 200 tries; three close together on the image, one in six.
    # Only with the floor found is a ball on a stand there apart (else the stand joins it through the
    # floor to the wall, which the image's sides cut: not judged).
    ball, stand = (2.5, -0.05, 0.05, 0.45, 0.55), (2.5, -0.02, 0.02, 0.55, CAMERA_HEIGHT_M)
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    ry = (v - K[1, 2]) / K[1, 1]
    z = np.full(u.shape, 3.0)
    below = ry > 1e-3
    z[below] = np.minimum(z[below], CAMERA_HEIGHT_M / ry[below])
    rx = (u - K[0, 2]) / K[0, 0]
    for zr, x0, x1, y0, y1 in (ball, stand):
        inside = (rx * zr >= x0) & (rx * zr <= x1) & (ry * zr >= y0) & (ry * zr <= y1)
        z[inside] = np.minimum(z[inside], zr)
    d = np.rint(z * 1000).astype(np.uint16)
    assert Bodies(d, K).apart(_points(d, ball))


def test_a_hand_flat_on_the_floor_is_not_judged() -> None:
    # Within the floor's band (a hand resting on it is as thin as the band) nothing is judged.
    d = _depth([TORSO, *LEGS, HEAD])
    p = np.array([[0.6, CAMERA_HEIGHT_M - 0.02, 2.2], [0.65, CAMERA_HEIGHT_M - 0.02, 2.25]])
    bodies = Bodies(d, K)
    assert bodies.width_m(p) is None and not bodies.apart(p)
