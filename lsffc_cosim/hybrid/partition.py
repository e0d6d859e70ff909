"""Partitioning into numerical and physical substructures, as the vRTHS benchmark does (F1_input_file.m).

The physical specimen (mass ``m_e``, damping ``c_e = 2 zeta_e sqrt(k_e m_e)``, stiffness ``k_e``) sits at one DOF
(DOF 0, the first storey, in the benchmark): ``ME = m_e e e^T`` etc. The numerical part is ``MN = M - ME``,
``CN = C - CE``, ``KN = K - KE`` and obeys ``MN x'' + CN x' + KN x = -M iota a_g - e F_e``, where ``F_e`` is the
force measured on the specimen. The ground-motion load uses the full ``M``: the specimen's inertia under the
ground motion is applied numerically, the lab specimen itself is not shaken.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .model import Structure, load_structure


@dataclass(frozen=True)
class Specimen:
    """Benchmark physical specimen (nominal values of F1_input_file.m)."""

    m_e: float = 29.13
    k_e: float = 1.19e6
    zeta_e: float = 0.0097
    dof: int = 0

    @property
    def c_e(self) -> float:
        return 2.0 * self.zeta_e * float(np.sqrt(self.k_e * self.m_e))


@dataclass(frozen=True)
class Partition:
    """Full structure, numerical part (MN, CN, KN), experimental part (ME, CE, KE), load vectors."""

    full: Structure
    specimen: Specimen | None
    MN: np.ndarray
    CN: np.ndarray
    KN: np.ndarray
    ME: np.ndarray
    CE: np.ndarray
    KE: np.ndarray
    iota: np.ndarray = field(repr=False)     # ground-motion influence vector (all ones: horizontal floors)
    e: np.ndarray = field(repr=False)        # where the measured specimen force acts

    @property
    def n_dof(self) -> int:
        return self.MN.shape[0]

    @property
    def dof(self) -> int:
        return self.specimen.dof if self.specimen else 0

    @property
    def ground_load(self) -> np.ndarray:
        """Load vector per unit ground acceleration: ``-M iota``."""
        return -self.full.M @ self.iota


def partition(structure, specimen: Specimen | None = Specimen()) -> Partition:
    """Split ``structure`` (a `Structure`, name or path); ``specimen=None`` keeps everything numerical."""
    s = load_structure(structure)
    n = s.n_dof
    z = np.zeros((n, n))
    e = np.zeros(n)
    ME, CE, KE = z.copy(), z.copy(), z.copy()
    if specimen is not None:
        d = specimen.dof
        if not 0 <= d < n:
            raise InputError(f"specimen dof {d} outside 0..{n - 1} of structure {s.name!r}")
        for name, val in (("m_e", specimen.m_e), ("k_e", specimen.k_e), ("zeta_e", specimen.zeta_e)):
            if not np.isfinite(val) or val < 0:
                raise InputError(f"specimen {name} must be finite and >= 0, got {val}")
        if specimen.m_e >= s.M[d, d]:
            raise InputError(f"specimen m_e = {specimen.m_e} kg is not smaller than M[{d},{d}] = {s.M[d, d]} kg")
        ME[d, d], CE[d, d], KE[d, d] = specimen.m_e, specimen.c_e, specimen.k_e
        e[d] = 1.0
    MN, CN, KN = s.M - ME, s.C - CE, s.K - KE
    if np.min(np.linalg.eigvalsh(MN)) <= 0:
        raise InputError(f"numerical mass matrix of {s.name!r} is not positive definite after partitioning")
    return Partition(full=s, specimen=specimen, MN=MN, CN=CN, KN=KN, ME=ME, CE=CE, KE=KE,
                     iota=np.ones(n), e=e)
