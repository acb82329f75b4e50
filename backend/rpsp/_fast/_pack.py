"""The one translation of a :class:`rpsp.model.Model` into kernel arguments."""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from ..model import Model, block_group_inertia


class Packed(NamedTuple):
    """The model's parameters as the kernels take them (SI units; numba passes the tuple by value)."""

    a: float            # base circle radius, |OA_i| (m)
    ca: float           # cos α
    sa: float           # sin α
    l_cyl: float        # cylinder mass centre from A_i (m)
    l_pis: float        # piston mass centre from B_i (m)
    l_pl: float         # PS leg length (m)
    m_mp: float         # masses (kg): platform, cabin, PS leg, cylinder, piston, block
    m_sc: float
    m_pl: float
    m_cyl: float
    m_pis: float
    m_bl: float
    d_sc: np.ndarray    # (3,) cabin mass centre in the platform frame (m)
    I_rot: np.ndarray   # (3, 3) platform + cabin + blocks inertia in the platform frame (kg·m²)
    J_axis: float       # a leg's (cylinder + piston) inertia about its R-joint axis (kg·m²)
    g: float            # gravity (m/s²)
    s_min: float        # stroke limits (m)
    s_max: float
    b_min: float        # slider offset limits (m)
    b_max: float
    gamma_max: float    # spherical-joint range (rad)
    cos_gamma: float    # cos gamma_max
    kci_min: float      # KCI threshold (eq. 96g)


@functools.lru_cache(maxsize=64)
def pack(model: Model) -> Packed:
    """The kernel arguments of ``model``, memoised per model (a Model never changes; the block inertia's
    einsum alone costs more than a one-pose kernel call)."""
    return Packed(
        a=float(model.a), ca=float(np.cos(model.alpha)), sa=float(np.sin(model.alpha)), l_cyl=float(model.l_cyl),
        l_pis=float(model.l_pis), l_pl=float(model.l_pl), m_mp=float(model.m_mp), m_sc=float(model.m_sc),
        m_pl=float(model.m_pl), m_cyl=float(model.m_cyl), m_pis=float(model.m_pis), m_bl=float(model.m_bl),
        d_sc=np.ascontiguousarray(model.d_sc, dtype=float),
        I_rot=np.ascontiguousarray(model.I_mp + model.I_sc + block_group_inertia(model), dtype=float),
        J_axis=float(model.I_cyl[0, 0] + model.I_pis[0, 0]), g=float(model.g), s_min=float(model.s_min),
        s_max=float(model.s_max), b_min=float(model.b_min), b_max=float(model.b_max),
        gamma_max=float(model.gamma_max), cos_gamma=math.cos(float(model.gamma_max)),
        kci_min=float(model.kci_min))
