"""Archive invariants of MOPSO (repository + grid) and MOGEO, checked after every iteration.

Small archives (15 members, population 20) so the full-archive paths (grid competition, 1 - CS overwrite)
run from the first iterations.
"""

import numpy as np

from rpsp.optimize import nondominated
from rpsp.optimize.base import Termination
from rpsp.optimize.mogeo import MOGEO
from rpsp.optimize.mopso import MOPSO
from rpsp.optimize.problems import ZDT1, ZDT2


class _CheckedMOPSO(MOPSO):
    def _advance(self, t, X, F, G):
        super()._advance(t, X, F, G)
        K = self.options["archive_size"]
        assert 1 <= len(self.rF) <= K
        assert len(self.rX) == len(self.rF) == len(self.rG) == len(self.rCV) == len(self.cube)
        # the repository is mutually non-dominated and duplicate-free
        assert len(nondominated(self.rF)) == len(self.rF)
        assert len(np.unique(self.rF, axis=0)) == len(self.rF)
        # every member sits in the cube the grid assigns it, inside the grid
        np.testing.assert_array_equal(self.cube, self.grid.locate(self.rF))
        assert np.all(self.cube >= 0)
        self.checked = getattr(self, "checked", 0) + 1


class _CheckedMOGEO(MOGEO):
    def _advance(self, t, X, F, G):
        super()._advance(t, X, F, G)
        K = self.options["archive_size"]
        assert len(self.aF) <= K and len(self.aX) == len(self.aF)
        # no member is strictly better than another in every objective (UpdateArchive.m's dominance)
        strictly = np.all(self.aF[None, :, :] < self.aF[:, None, :], axis=2)
        assert not strictly.any()
        self.checked = getattr(self, "checked", 0) + 1


def test_mopso_repository_invariants():
    for P in (ZDT1, ZDT2):
        alg = _CheckedMOPSO(archive_size=15)
        alg.run(P(10), 20, Termination(iterations=40), np.random.default_rng(0))
        assert alg.checked == 40


def test_mogeo_archive_invariants():
    for P in (ZDT1, ZDT2):
        alg = _CheckedMOGEO(archive_size=15)
        alg.run(P(10), 20, Termination(iterations=40), np.random.default_rng(0))
        assert alg.checked == 40
