"""The package of compiled kernels (rpsp._fast) as a whole: its promise that the core runs without numba, on
the numpy paths, with the same results, and its rule that the kernels import nothing from the modules they
accelerate. Each kernel's equality test against its numpy reference sits with that reference's tests."""

from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest

from tests._support import assert_close

#: Run in a fresh interpreter in which ``import numba`` fails (as it does when numba is missing or does not
#: support the installed NumPy): every public path the compiled kernels accelerate, results pickled.
_SCRIPT = r"""
import pickle, sys
sys.modules["numba"] = None  # import numba now raises ImportError
import numpy as np
from rpsp import _fast
from rpsp.dynamics import dynamics_terms, leg_power_tensor
from rpsp.kinematics import evaluate_constraints
from rpsp.model import make_model
from rpsp.objectives import evaluate_design, resolve_resolution
from rpsp.objectives.power import maximise_power

assert not _fast.HAVE_NUMBA and "numba" not in {m.split(".")[0] for m in sys.modules if sys.modules[m]}
_fast.warmup()  # a no-op
try:
    dynamics_terms(make_model(0.83, 0.46), np.zeros((1, 4)), np.zeros((1, 4)), np.zeros((1, 4)), backend="numba")
    raise AssertionError("backend='numba' accepted without numba")
except ValueError as exc:
    assert "numba is not installed" in str(exc)
print(pickle.dumps(compute(evaluate_constraints, dynamics_terms, leg_power_tensor, maximise_power,
                           evaluate_design, resolve_resolution, make_model)).hex())
"""


def _compute(evaluate_constraints, dynamics_terms, leg_power_tensor, maximise_power, evaluate_design,
             resolve_resolution, make_model):
    """The results compared across the two interpreters (the same function runs in both)."""
    import numpy as np
    rng = np.random.default_rng(7)
    m = make_model(0.83, 0.46)
    n = 400
    q = np.column_stack([rng.uniform(1.5, 2.2, n), rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-2, 2, n)])
    qd, qdd = rng.normal(size=(n, 4)), rng.normal(size=(n, 4))
    c = evaluate_constraints(m, q, with_kci=True)
    d = dynamics_terms(m, q, qd, qdd)
    S = leg_power_tensor(m, q[c.feasible])
    out = {"violated": c.violated, "tilt": c.tilt, "joint_angle": c.joint_angle, "kci": c.kci,
           "M": d.M, "Q": d.Q, "J_s": d.J_s, "S": S, "lam": maximise_power(S).lam}
    # a design with a workspace (lattice, boundary sub-points, λ_pt) and a geometrically empty one (probe
    # violation report)
    for a, alpha in [(0.83, 0.46), (1.464, 0.325)]:
        e = evaluate_design(make_model(a, alpha), resolve_resolution("coarse")).to_dict()
        out[f"design {a}, {alpha}"] = {k: v for k, v in e.items() if k != "wall_s"}
    return out


@pytest.mark.timeout(600)
def test_without_numba_the_numpy_paths_give_the_compiled_results(tmp_path):
    import inspect

    from rpsp import _fast
    from rpsp.dynamics import dynamics_terms, leg_power_tensor
    from rpsp.kinematics import evaluate_constraints
    from rpsp.model import make_model
    from rpsp.objectives import evaluate_design, resolve_resolution
    from rpsp.objectives.power import maximise_power
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed: the whole suite runs the numpy paths")
    script = inspect.getsource(_compute).replace("def _compute(", "def compute(") + _SCRIPT
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    numpy_paths = pickle.loads(bytes.fromhex(run.stdout.strip().splitlines()[-1]))
    compiled = _compute(evaluate_constraints, dynamics_terms, leg_power_tensor, maximise_power, evaluate_design,
                        resolve_resolution, make_model)
    assert numpy_paths.keys() == compiled.keys()
    for name in ("violated",):
        assert np.array_equal(numpy_paths[name], compiled[name]), name
    for name in ("tilt", "joint_angle", "kci", "M", "Q", "J_s", "S", "lam"):
        assert_close(numpy_paths[name], compiled[name], rtol=1e-9, atol=1e-12, what=name)
    for key in (k for k in compiled if k.startswith("design")):
        ref, got = compiled[key], numpy_paths[key]
        assert got.keys() == ref.keys(), key
        for k, v in ref.items():
            if k == "max_residual":  # a convergence diagnostic: both converged, not to the same last digits
                assert (v is None) == (got[k] is None) and (v is None or max(v, got[k]) < 1e-7), (key, v, got[k])
            elif isinstance(v, float) or (isinstance(v, list) and v and all(isinstance(x, float) for x in v)):
                assert_close(got[k], v, rtol=1e-9, atol=1e-12, what=f"{key}: {k}")
            else:
                assert got[k] == v, f"{key}: {k}: {got[k]!r} != {v!r}"
    assert compiled["design 0.83, 0.46"]["n_feasible"] > 0 and compiled["design 1.464, 0.325"]["empty"]


def test_the_kernels_import_nothing_from_the_modules_they_accelerate():
    code = "import sys, rpsp._fast; print(' '.join(sorted(m for m in sys.modules if m.startswith('rpsp'))))"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    loaded = set(run.stdout.split())
    assert {"rpsp._fast.kinematics", "rpsp._fast.dynamics", "rpsp._fast.power", "rpsp._fast.workspace"} <= loaded
    assert loaded - {"rpsp", "rpsp.model"} == {m for m in loaded if m.startswith("rpsp._fast")}, loaded


_WARM_SCRIPT = r"""
import numpy as np
from rpsp import _fast
from rpsp._fast import _eig, dynamics, kinematics, power, workspace


def signatures():
    return {f"{mod.__name__}.{k}": len(v.signatures) for mod in (_eig, dynamics, kinematics, power, workspace)
            for k, v in vars(mod).items() if hasattr(v, "signatures") and hasattr(v, "py_func")}


_fast.warmup()
warm = signatures()
from rpsp.dynamics import dynamics_terms, leg_power_tensor
from rpsp.kinematics import evaluate_constraints
from rpsp.model import make_model
from rpsp.objectives import evaluate_design, resolve_resolution

m = make_model(0.83, 0.46)
q = np.array([[1.9, 0.05, -0.03, 0.1], [1.8, -0.1, 0.2, 0.3]])
evaluate_constraints(m, q)
dynamics_terms(m, q, q, q)
leg_power_tensor(m, q)
for design in [(0.83, 0.46), (1.464, 0.325)]:
    evaluate_design(make_model(*design), resolve_resolution("coarse"))
after = signatures()
cold = sorted(k for k, n in warm.items() if n == 0 and (k.endswith("_kernel") or k.endswith("_coeffs")))
print(len(cold), {k: (warm[k], n) for k, n in after.items() if n != warm[k]}, cold)
"""


def test_the_warm_up_compiles_what_the_public_paths_run():
    """The worker and the API report ready after the warm-up: no public path may compile a kernel after it
    (a kernel called with other argument types, e.g. a read-only array, compiles again, ~10 s)."""
    from rpsp import _fast
    if not _fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    run = subprocess.run([sys.executable, "-c", _WARM_SCRIPT], capture_output=True, text=True, timeout=600,
                         check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    # the kernels Python calls are compiled by the warm-up, and nothing compiles after it
    assert run.stdout.split() == ["0", "{}", "[]"], run.stdout
