"""The calibration JSON (docs/formats.md#calibration-json, "tensorcal-calibration/1") and its
application to raw vectors, as `tensorcal apply` does it (calib/model.h,
calib/tensor.h).

    cal = Calibration.load("calibration.json")
    out = cal.apply(raw)              # raw: (N, 4, 3) raw sensor vectors, nT
    out.b, out["b"]                   # (N, 4, 3) calibrated vectors, nT
    out.centre, out.tmi               # (N, 3) and (N,), nT
    out.tensor                        # (N, 3, 3) symmetric, trace-free, nT/m

Each sensor's correction is b = T.M.(r - i) with T = Rz(gamma).Ry(beta).Rx(alpha)
and M = (C.A)^-1 in the closed form of docs/spec.md#the-sensor-error-model; the file holds angles in
degrees, converted here once. The common mistake is to pass (N, 3, 4) or a flat
(N, 12): the shape is checked.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from typing import Any, Dict, Iterator, List, Optional

FORMAT = "tensorcal-calibration/1"
SENSORS = 4
# The 12 keys of a sensor in file order (docs/formats.md#calibration-json).
PARAM_KEYS = ("theta_deg", "phi_deg", "psi_deg", "cx", "cy", "cz",
              "ix_nT", "iy_nT", "iz_nT", "alpha_deg", "beta_deg", "gamma_deg")


def _numpy():
    try:
        import numpy
    except ImportError as e:  # the package itself works without numpy
        raise ImportError("Calibration.apply needs numpy (Debian: python3-numpy)") from e
    return numpy


@dataclasses.dataclass(frozen=True)
class SensorParams:
    """One sensor's 12 parameters; angles in radians (the file has degrees)."""

    id: int
    theta: float
    phi: float
    psi: float
    cx: float
    cy: float
    cz: float
    ix: float
    iy: float
    iz: float
    alpha: float
    beta: float
    gamma: float

    def correction_matrix(self) -> List[List[float]]:
        """M = (C.A)^-1, upper triangular (calib::CorrectionMatrix)."""
        kx = 1.0 / (self.cx * math.cos(self.phi) * math.cos(self.theta))
        ky = 1.0 / (self.cy * math.cos(self.psi))
        kz = 1.0 / self.cz
        m = -math.tan(self.theta)
        n = -math.tan(self.psi)
        g = ((math.sin(self.theta) * math.sin(self.psi) * math.cos(self.phi)
              - math.sin(self.phi) * math.cos(self.psi))
             / (math.cos(self.theta) * math.cos(self.psi) * math.cos(self.phi)))
        return [[kx, m * ky, g * kz], [0.0, ky, n * kz], [0.0, 0.0, kz]]

    def calibration_matrix(self) -> List[List[float]]:
        """G = T.M, so that b = G.(r - i) (calib::CalibrationMatrix)."""
        ca, sa = math.cos(self.alpha), math.sin(self.alpha)
        cb, sb = math.cos(self.beta), math.sin(self.beta)
        cg, sg = math.cos(self.gamma), math.sin(self.gamma)
        rx = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]
        ry = [[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]]
        rz = [[cg, -sg, 0.0], [sg, cg, 0.0], [0.0, 0.0, 1.0]]
        return _matmul(_matmul(_matmul(rz, ry), rx), self.correction_matrix())


def _matmul(a: List[List[float]], b: List[List[float]]) -> List[List[float]]:
    """3x3 product summed left to right, as Eigen's fixed-size product does: the
    same doubles as the C++ to the last bit, which a BLAS call does not promise."""
    return [[(a[i][0] * b[0][j] + a[i][1] * b[1][j]) + a[i][2] * b[2][j] for j in range(3)]
            for i in range(3)]


class Applied(Mapping):
    """What Calibration.apply returns: attributes and mapping keys b, centre, tmi,
    tensor, and measured (N, 6: Bxx, Bxy, Bxz, Byx, Byy, Byz as measured, before
    the tensor is made symmetric)."""

    KEYS = ("b", "centre", "tmi", "tensor", "measured")

    def __init__(self, **arrays: Any):
        self._arrays = {k: arrays[k] for k in self.KEYS}

    def __getitem__(self, key: str) -> Any:
        return self._arrays[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.KEYS)

    def __len__(self) -> int:
        return len(self.KEYS)

    def __getattr__(self, key: str) -> Any:
        try:
            return self.__dict__["_arrays"][key]
        except KeyError:
            raise AttributeError(key) from None

    def __repr__(self) -> str:
        return f"Applied(N={len(self._arrays['tmi'])})"


class Calibration:
    """A calibration file; `data` keeps every member, known or not."""

    def __init__(self, data: Dict[str, Any], name: str = "<calibration>"):
        fmt = data.get("format") if isinstance(data, dict) else None
        if fmt != FORMAT:
            raise ValueError(f"{name}: unknown format {fmt!r} (expected {FORMAT!r})")
        self.data = data
        self.name = name
        self.method: str = data.get("method", "")
        self.created: str = data.get("created", "")
        self.baseline_m = float(data["baseline_m"])
        if not self.baseline_m > 0:
            raise ValueError(f"{name}: baseline_m must be > 0")
        sensors = data.get("sensors")
        if not isinstance(sensors, list) or len(sensors) != SENSORS:
            raise ValueError(f"{name}: 'sensors' must be an array of 4 objects")
        self.sensors = [self._sensor(s, n) for n, s in enumerate(sensors)]

    def _sensor(self, s: Dict[str, Any], n: int) -> SensorParams:
        if s.get("id") != n + 1:
            raise ValueError(f"{self.name}: sensors[{n}] has id {s.get('id')!r}, "
                             f"expected {n + 1}")
        missing = [k for k in PARAM_KEYS if k not in s]
        if missing:
            raise ValueError(f"{self.name}: sensor {n + 1} lacks {missing[0]!r}")
        v = [float(s[k]) for k in PARAM_KEYS]
        for k in (0, 1, 2, 9, 10, 11):
            v[k] = v[k] * (math.pi / 180.0)
        if min(v[3:6]) <= 0:
            raise ValueError(f"{self.name}: sensor {n + 1} has a non-positive scale factor")
        return SensorParams(n + 1, *v)

    @classmethod
    def load(cls, path) -> "Calibration":
        with open(path, encoding="utf-8") as f:
            try:
                data = json.load(f)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}: not valid JSON: {e}") from e
        return cls(data, str(path))

    @property
    def verdict(self) -> Optional[str]:
        return self.data.get("quality", {}).get("verdict")

    def apply(self, raw) -> Applied:
        """Calibrated vectors and the tensor from raw (N, 4, 3) vectors in nT."""
        np = _numpy()
        r = np.asarray(raw, dtype=float)
        if r.ndim == 2 and r.shape == (SENSORS, 3):
            r = r[np.newaxis]
        if r.ndim != 3 or r.shape[1:] != (SENSORS, 3):
            raise ValueError(f"raw must have shape (N, 4, 3), got {r.shape}")
        g = np.array([s.calibration_matrix() for s in self.sensors])  # (4, 3, 3)
        bias = np.array([[s.ix, s.iy, s.iz] for s in self.sensors])  # (4, 3)
        d = r - bias  # (N, 4, 3)
        # b_i = (G_i0 d_0 + G_i1 d_1) + G_i2 d_2, in Eigen's order (see _matmul).
        b = ((g[:, :, 0] * d[:, :, 0, None] + g[:, :, 1] * d[:, :, 1, None])
             + g[:, :, 2] * d[:, :, 2, None])
        return tensor_of(b, self.baseline_m)


def tensor_of(b, baseline_m: float) -> Applied:
    """The gradient tensor of docs/spec.md#the-tensor from calibrated (N, 4, 3) vectors."""
    np = _numpy()
    dx = (b[:, 0] - b[:, 1]) / baseline_m  # sensor 2 -> 1 along x
    dy = (b[:, 2] - b[:, 3]) / baseline_m  # sensor 4 -> 3 along y
    bxy = (dy[:, 0] + dx[:, 1]) / 2.0
    bzz = -(dx[:, 0] + dy[:, 1])
    tensor = np.empty((len(b), 3, 3))
    tensor[:, 0] = np.stack([dx[:, 0], bxy, dx[:, 2]], axis=1)
    tensor[:, 1] = np.stack([bxy, dy[:, 1], dy[:, 2]], axis=1)
    tensor[:, 2] = np.stack([dx[:, 2], dy[:, 2], bzz], axis=1)
    measured = np.stack([dx[:, 0], dy[:, 0], dx[:, 2], dx[:, 1], dy[:, 1], dy[:, 2]], axis=1)
    centre = (b[:, 0] + b[:, 1] + b[:, 2] + b[:, 3]) / 4.0
    return Applied(b=b, centre=centre, tmi=np.linalg.norm(centre, axis=1), tensor=tensor,
                   measured=measured)
