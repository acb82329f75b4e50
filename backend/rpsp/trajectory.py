"""Platform trajectories: the paper's eq. 98 with analytic derivatives, and smooth splines through samples."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.interpolate import make_interp_spline

from .kinematics import PHI_Y_LIMIT

#: Eq. 98 runs over 0 ≤ t ≤ 2π s.
PAPER_T_END = 2 * math.pi
#: Eq. 103 as printed: q(0) and q̇(0).
PAPER_Q0 = np.array([0.96, 0.47, 0.5, 0.4])
PAPER_QD0 = np.array([0.24, 0.0, -0.08, 0.1])

MAX_SAMPLES = 100_000


@dataclass(frozen=True)
class Trajectory:
    """q(t), q̇(t), q̈(t) on [t_start, t_end]; ``__call__(t)`` returns three (N, 4) arrays."""

    fn: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    t_start: float
    t_end: float
    kind: str = "custom"

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.fn(t)

    def sample(self, n: int) -> np.ndarray:
        if not (2 <= n <= MAX_SAMPLES):
            raise ValueError(f"n_samples: must be in [2, {MAX_SAMPLES}], got {n}")
        return np.linspace(self.t_start, self.t_end, n)

    def evaluate(self, t, name: str = "trajectory") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``self(t)`` for times checked by :func:`check_times`, with every output checked to be a finite
        (n, 4) array: a ``ValueError`` naming q, q̇ or q̈ and the first bad time otherwise."""
        t = check_times(t)
        out = self(t)
        if not (isinstance(out, tuple) and len(out) == 3):
            raise ValueError(f"{name}: must return (q, qd, qdd), got {type(out).__name__}")
        res = []
        for label, x in zip(("q", "qd", "qdd"), out):
            x = np.asarray(x, dtype=float)
            if x.shape != (t.size, 4):
                raise ValueError(f"{name}: {label} must have shape ({t.size}, 4), got {x.shape}")
            bad = ~np.all(np.isfinite(x), axis=1)
            if bad.any():
                k = int(np.argmax(bad))
                raise ValueError(f"{name}: {label} is NaN or inf at t = {t[k]:.9g} s (sample {k})")
            res.append(x)
        return res[0], res[1], res[2]


def check_times(t, name: str = "t") -> np.ndarray:
    """Sample times as a float array: 1-D, finite, 1 to MAX_SAMPLES of them (the one cap on every path)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"{name}: must be a non-empty 1-D array of times, got shape {t.shape}")
    if t.size > MAX_SAMPLES:
        raise ValueError(f"{name}: at most {MAX_SAMPLES} samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name}: times must be finite (no NaN or inf)")
    return t


def _paper(t: np.ndarray):
    s02, c02 = np.sin(0.2 * t), np.cos(0.2 * t)
    s1, c1 = np.sin(t), np.cos(t)
    q = np.stack([1.2 * (s02 + 0.8 * c02), 0.37 + 0.1 * c1, 0.2 * (c02 - 0.4 * s1) + 0.3, 0.1 * s1 + 0.4], -1)
    qd = np.stack([1.2 * (0.2 * c02 - 0.16 * s02), -0.1 * s1, 0.2 * (-0.2 * s02 - 0.4 * c1), 0.1 * c1], -1)
    qdd = np.stack([1.2 * (-0.04 * s02 - 0.032 * c02), -0.1 * c1, 0.2 * (-0.04 * c02 + 0.4 * s1), -0.1 * s1], -1)
    return q, qd, qdd


def paper_trajectory() -> Trajectory:
    """Eq. 98: h = 1.2(sin 0.2t + 0.8 cos 0.2t), φx = 0.37 + 0.1 cos t, φy = 0.2(cos 0.2t − 0.4 sin t) + 0.3,
    φz = 0.1 sin t + 0.4, for 0 ≤ t ≤ 2π s, with exact first and second derivatives."""
    return Trajectory(_paper, 0.0, PAPER_T_END, kind="paper")


def spline_trajectory(t, q) -> Trajectory:
    """A C²-smooth interpolant of samples (t_k, q_k); its analytic derivatives give q̇ and q̈.

    Quintic splines from 6 samples on (cubic for 4-5). Needs ≥ 4 samples, strictly increasing finite times
    and finite poses of shape (n, 4).
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t: must be a 1-D list of times, got shape {t.shape}")
    if q.shape != (t.size, 4):
        raise ValueError(f"q: must have shape ({t.size}, 4) to match t, got {q.shape}")
    if t.size < 4:
        raise ValueError(f"t: a trajectory needs at least 4 samples, got {t.size}")
    if t.size > MAX_SAMPLES:
        raise ValueError(f"t: at most {MAX_SAMPLES} samples, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise ValueError("t, q: samples must be finite (no NaN or inf)")
    if np.any(np.diff(t) <= 0):
        bad = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"t: times must be strictly increasing (t[{bad + 1}] = {t[bad + 1]} <= t[{bad}] = {t[bad]})")
    k = 5 if t.size >= 6 else 3
    spl = make_interp_spline(t, q, k=k)
    d1, d2 = spl.derivative(1), spl.derivative(2)
    t0, t1 = float(t[0]), float(t[-1])

    def fn(tt: np.ndarray):
        tt = np.clip(tt, t0, t1)
        return spl(tt), d1(tt), d2(tt)

    return Trajectory(fn, t0, t1, kind="samples")


#: The four pose axes a single-axis test motion can move, in the order of q = [h, φx, φy, φz].
SINE_AXES: tuple[str, ...] = ("h", "phi_x", "phi_y", "phi_z")


def _finite_number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v}")
    return v


def sine_trajectory(axis: str, amplitude: float, frequency: float, centre, duration: float,
                    name: str = "trajectory") -> Trajectory:
    """A single-axis sinusoidal test motion: q(t) = centre + amplitude·sin(2πf·t) on ``axis``, the other
    three coordinates held at the centre, for 0 ≤ t ≤ duration s, with exact first and second derivatives
    (q̇ = A·ω·cos ωt, q̈ = −A·ω²·sin ωt, ω = 2πf).

    ``axis`` is one of :data:`SINE_AXES`; ``amplitude`` in m (``h``) or rad, ≥ 0; ``frequency`` in Hz, > 0;
    ``centre`` the pose [h (m), φx, φy, φz (rad)]; ``duration`` in s, > 0. The whole motion must stay in the
    Euler-angle domain (h > 0, |φy| < π/2). A ``ValueError`` names ``<name>.<field>`` otherwise.
    """
    if axis not in SINE_AXES:
        raise ValueError(f"{name}.axis: must be one of {list(SINE_AXES)}, got {axis!r}")
    amp = _finite_number(f"{name}.amplitude", amplitude)
    if amp < 0:
        raise ValueError(f"{name}.amplitude: must be >= 0 (m or rad), got {amp}")
    f = _finite_number(f"{name}.frequency", frequency)
    if f <= 0:
        raise ValueError(f"{name}.frequency: must be > 0 Hz, got {f}")
    dur = _finite_number(f"{name}.duration", duration)
    if dur <= 0:
        raise ValueError(f"{name}.duration: must be > 0 s, got {dur}")
    if isinstance(centre, (str, bytes)) or not hasattr(centre, "__len__") or len(centre) != 4:
        raise ValueError(f"{name}.centre: must be 4 numbers [h, phi_x, phi_y, phi_z], got {centre!r}")
    c = np.array([_finite_number(f"{name}.centre[{k}]", v) for k, v in enumerate(centre)])
    j = SINE_AXES.index(axis)
    if c[0] <= 0:
        raise ValueError(f"{name}.centre[0]: the heave must be > 0 m, got {c[0]}")
    if abs(c[2]) >= PHI_Y_LIMIT:
        raise ValueError(f"{name}.centre[2]: |phi_y| must be below pi/2 (Euler-angle singularity of eq. 4)")
    if j == 0 and c[0] - amp <= 0:
        raise ValueError(f"{name}.amplitude: the heave must stay > 0 m, but centre h - amplitude = {c[0] - amp} m")
    if j == 2 and abs(c[2]) + amp >= PHI_Y_LIMIT:
        raise ValueError(f"{name}.amplitude: |phi_y| reaches {abs(c[2]) + amp} rad; it must stay below pi/2 "
                         f"(Euler-angle singularity of eq. 4)")
    w = 2 * math.pi * f
    c.setflags(write=False)

    def fn(t: np.ndarray):
        s, co = np.sin(w * t), np.cos(w * t)
        q = np.broadcast_to(c, (t.size, 4)).copy()
        qd = np.zeros((t.size, 4))
        qdd = np.zeros((t.size, 4))
        q[:, j] += amp * s
        qd[:, j] = amp * w * co
        qdd[:, j] = -amp * w * w * s
        return q, qd, qdd

    return Trajectory(fn, 0.0, dur, kind="sine")
