"""Per-person skin colour, learnt live: from a face someone vouches for, then from the followed hand.

With ``skin.calibration.mode: auto`` the skin branch keeps a ``PersonModel`` (a Gaussian over the
person's chroma, ``colour.fit_person``) and, once it has one, tests the depth band with it instead
of the generic colour test (``colour.person_mask``): the colour of this person in this light, so a
colour cast or an unusual skin tone no longer loses the hand, and clothes of another colour are not
skin. It learns only from

- the middle of a face the skeleton's ``/head``, the head finder or the face detector vouches for
  (cheeks and nose, at the face's depth), and
- the followed hand when it is a whole, confirmed hand on a healthy arm,

and a new sample only moves the model when it is near it already (a sleeve or a box never pulls it
away). With nothing new for ``EXPIRE_S`` the model is dropped: the next person starts from the
generic test again. ``mode: fixed`` uses the operator's model from the configuration instead.
"""

from __future__ import annotations

import numpy as np

from pipeline.skin.colour import PersonModel, fit_person, ycrcb

RATE = {"face": 0.5, "hand": 0.3}  # how far one new sample moves the model
NEAR = 3.0  # a hand sample is blended only when its mean is this near the model (Mahalanobis)
EXPIRE_S = 5.0


def face_pixels(rgb: np.ndarray, K: np.ndarray, head_m: np.ndarray, u: np.ndarray, v: np.ndarray,
                z: np.ndarray) -> np.ndarray:
    """Depth-band pixels (``u``, ``v``, ``z`` metres) of a face's middle: 5 cm either side of the head
    centre's projection, from 3 cm above it to 5 cm below, at the face's depth (8 cm before the centre)."""
    zc = float(head_m[2])
    if zc <= 0.3:
        return np.zeros((0, 3), np.uint8)
    face_z = zc - 0.08
    uc = K[0, 0] * head_m[0] / zc + K[0, 2]
    vc = K[1, 1] * head_m[1] / zc + K[1, 2]
    ppm = K[0, 0] / face_z
    sel = ((np.abs(u - uc) < 0.05 * ppm) & (v > vc - 0.03 * ppm) & (v < vc + 0.05 * ppm)
           & (np.abs(z - face_z) < 0.06))
    return rgb[v[sel], u[sel]]


class PersonCalibrator:
    """The live per-person skin model; ``model`` is None until a vouched-for sample was seen."""

    def __init__(self) -> None:
        self.model: PersonModel | None = None
        self.source: str | None = None
        self.updated_s: float | None = None

    def reset(self) -> None:
        self.model, self.source, self.updated_s = None, None, None

    def current(self, stamp_s: float) -> PersonModel | None:
        if self.updated_s is not None and stamp_s - self.updated_s > EXPIRE_S:
            self.reset()
        return self.model

    def learn(self, pixels_rgb: np.ndarray, stamp_s: float, source: str) -> bool:
        """Fold a sample of the person's skin into the model; True if it was used."""
        new = fit_person(pixels_rgb)
        if new is None:
            return False
        old = self.current(stamp_s)
        if old is None:
            self.model = new
        else:
            # A vouched-for face is this person's skin in this light, whatever the model said; a hand
            # sample must agree with the model (a sleeve or a box in the hand's box never moves it).
            d = float(old.distance(np.array([[0.0, new.mean[0], new.mean[1]]]))[0])
            if source != "face" and d > NEAR:
                return False
            rate = RATE.get(source, 0.3)
            m = (1 - rate) * np.asarray(old.mean) + rate * np.asarray(new.mean)
            c = (1 - rate) * np.asarray(old.cov) + rate * np.asarray(new.cov)
            self.model = PersonModel((float(m[0]), float(m[1])), (float(c[0]), float(c[1]), float(c[2])),
                                     old.samples + new.samples)
        self.source, self.updated_s = source, stamp_s
        return True

    def snapshot(self) -> dict[str, object] | None:
        if self.model is None:
            return None
        return {"crcb_mean": [round(x, 2) for x in self.model.mean], "crcb_cov": [round(x, 2) for x in self.model.cov],
                "samples": self.model.samples, "source": self.source}


def model_of(mean: tuple[float, float] | None, cov: tuple[float, float, float] | None) -> PersonModel | None:
    return None if mean is None or cov is None else PersonModel(mean, cov)


__all__ = ["PersonCalibrator", "face_pixels", "model_of", "ycrcb"]
