"""Parameters, presets and validation of rpsp.model."""

import json
import math

import numpy as np
import pytest

from rpsp.model import PARAMETERS, PRESETS, TABLE_I_DESIGNS, make_model


def test_presets_differ_only_in_kci():
    p, d = PRESETS["paper"], PRESETS["default"]
    assert p["kci_min"] == 0.3 and d["kci_min"] == 0.05
    assert {k for k in p if p[k] != d[k]} == {"kci_min"}


def test_appendix_a_values():
    m = make_model(0.83, 0.46, preset="paper")
    assert m.m_sc == 14.0 and m.l_cyl == 0.55 and m.s_min == 1.8 and m.s_max == 2.2
    assert np.allclose(np.diag(m.I_sc), [10.82, 7.33, 8.54])
    assert np.allclose(m.d_sc, [0, 0, 1.1])
    assert math.isclose(m.gamma_max, math.radians(40))
    assert math.isclose(m.total_mass, 1.5 + 3.5 + 14 + 4 * (1.75 + 1.65 + 0.25))


def test_model_is_immutable():
    m = make_model(0.83, 0.46)
    with pytest.raises(Exception):
        m.a = 1.0
    with pytest.raises(ValueError):
        m.I_mp[0, 0] = 5.0


def test_r_mp_matches_eq_2():
    m = make_model(0.9, 0.3)
    c, s = math.cos(0.3), math.sin(0.3)
    assert np.allclose(m.r_mp, [[c, -s, 0], [c, s, 0], [-c, s, 0], [-c, -s, 0]])


@pytest.mark.parametrize("kwargs, field", [
    (dict(a=float("nan"), alpha=0.4), "a"),
    (dict(a=0.8, alpha=float("inf")), "alpha"),
    (dict(a=0.8, alpha=-0.1), "alpha"),
    (dict(a=0.8, alpha=1.6), "alpha"),
    (dict(a=0.3, alpha=0.4), "a"),
    (dict(a=2.0, alpha=0.4), "a"),
    (dict(a=0.8, alpha=0.4, params={"m_sc": -1}), "m_sc"),
    (dict(a=0.8, alpha=0.4, params={"l_pl": 0}), "l_pl"),
    (dict(a=0.8, alpha=0.4, params={"I_sc": [1, 1, -1]}), "I_sc"),
    (dict(a=0.8, alpha=0.4, params={"I_bl": [1, 1, 5]}), "I_bl"),
    (dict(a=0.8, alpha=0.4, params={"I_mp": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}), "I_mp"),
    (dict(a=0.8, alpha=0.4, params={"bogus": 1}), "bogus"),
    (dict(a=0.8, alpha=0.4, params={"s_min": 3.0}), "s_min"),
    (dict(a=0.8, alpha=0.4, params={"kci_min": 1.5}), "kci_min"),
    (dict(a=0.8, alpha=0.4, params={"d_sc": [0, float("nan"), 1]}), "d_sc"),
    (dict(a=0.8, alpha=0.4, params={"m_pis": "heavy"}), "m_pis"),
    (dict(a=0.8, alpha=0.4, preset="nope"), "preset"),
])
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_model(**kwargs)


def test_range_messages_print_a_unit_only_for_dimensional_quantities():
    """kci_min is dimensionless (unit "1"): its message read 'kci_min: must be >= 0 1, got -0.1'."""
    with pytest.raises(ValueError) as e:
        make_model(0.8, 0.4, params={"kci_min": -0.1})
    assert str(e.value) == "kci_min: must be >= 0, got -0.1"
    # the messages of quantities with a unit are unchanged
    with pytest.raises(ValueError) as e:
        make_model(0.8, 0.4, params={"m_sc": -1})
    assert str(e.value) == "m_sc: must be >= 0 kg, got -1.0"
    with pytest.raises(ValueError) as e:
        make_model(0.8, 0.4, params={"l_pl": 0})
    assert str(e.value) == "l_pl: must be > 0 m, got 0.0"


def test_cache_key_stable_and_sensitive():
    a = make_model(0.83, 0.46)
    assert a.cache_key() == make_model(0.83, 0.46).cache_key()
    assert a.cache_key() != make_model(0.83, 0.47).cache_key()
    assert a.cache_key() != make_model(0.83, 0.46, params={"m_sc": 15}).cache_key()
    # the paper preset with kci_min overridden to 0.05 is the same machine as default
    assert a.cache_key() == make_model(0.83, 0.46, preset="paper", params={"kci_min": 0.05}).cache_key()


def test_cache_key_is_exact_not_rounded():
    """Floats enter the key unrounded: a one-ulp change is another key (another model's numbers), while
    equal doubles however written (int, float, numpy scalar, a JSON round trip) are one key."""
    a = make_model(0.8, 0.46)
    assert 0.7 + 0.1 != 0.8
    assert make_model(0.7 + 0.1, 0.46).cache_key() != a.cache_key()
    assert make_model(0.83, 0.46, params={"m_sc": math.nextafter(15.0, 16.0)}).cache_key() \
        != make_model(0.83, 0.46, params={"m_sc": 15.0}).cache_key()
    assert make_model(0.83, 0.46, params={"m_sc": 15}).cache_key() \
        == make_model(0.83, 0.46, params={"m_sc": np.float64(15.0)}).cache_key()
    d = json.loads(json.dumps(a.to_dict()))
    again = make_model(d.pop("a"), d.pop("alpha"), preset=d.pop("preset"), params=d)
    assert again.cache_key() == a.cache_key()


def test_overrides_and_with_params():
    m = make_model(0.83, 0.46, params={"m_sc": 20.0})
    assert m.overrides() == {"m_sc": 20.0}
    m2 = m.with_params(alpha=0.5, m_bl=0.3)
    assert m2.alpha == 0.5 and m2.m_bl == 0.3 and m2.m_sc == 20.0
    with pytest.raises(ValueError, match="m_bl"):
        m.with_params(m_bl=-1)


def test_every_parameter_documented_with_unit():
    m = make_model()
    for name in m.to_dict():
        if name != "preset":
            assert name in PARAMETERS and PARAMETERS[name].unit
    assert set(TABLE_I_DESIGNS) == {"mogeo_1", "mogeo_2", "mopso_1", "mopso_2", "non_optimal"}


@pytest.mark.parametrize("kwargs, field", [
    (dict(a=True, alpha=0.5), "a"),
    (dict(a=0.8, alpha=False), "alpha"),
    (dict(a="0.8", alpha=0.5), "a"),
    (dict(a=0.8, alpha="0.5"), "alpha"),
    (dict(a=0.8, alpha=np.bool_(True)), "alpha"),
    (dict(a=0.8, alpha=None, params={"m_sc": True}), "m_sc"),
    (dict(a=0.8, alpha=0.5, params={"m_sc": "14"}), "m_sc"),
    (dict(a=0.8, alpha=0.5, params={"d_sc": [0.0, True, 1.1]}), "d_sc"),
    (dict(a=0.8, alpha=0.5, params={"I_sc": ["10", "7", "8"]}), "I_sc"),
    (dict(a=0.8, alpha=0.5, params={"I_mp": [[1, 0], [0, 1, 0], [0, 0, 1]]}), "I_mp"),
])
def test_non_numbers_are_refused_naming_the_field(kwargs, field):
    """make_model(True, 0.5) used to build a = 1.0, and numeric strings were parsed."""
    with pytest.raises(ValueError, match=rf"^{field}: must be"):
        make_model(**kwargs)


def test_numpy_scalars_and_ints_are_numbers():
    m = make_model(np.float64(0.8), np.int64(0), params={"m_sc": 15, "g": np.float32(9.5),
                                                          "d_sc": np.array([0, 0, 1]), "I_sc": np.eye(3)})
    assert (m.a, m.alpha, m.m_sc, m.g) == (0.8, 0.0, 15.0, 9.5)
    assert make_model(1, np.array(0.5)).a == 1.0
    assert m.with_params(a=np.float32(0.5)).a == 0.5
    with pytest.raises(ValueError, match="^a: must be a number"):
        m.with_params(a=True)


def test_a_joint_that_cannot_turn_is_refused():
    """gamma_max = 5e-324 (schemathesis) made the lattice cell 0 and evaluate_design divide by zero."""
    import pytest
    from rpsp.model import GAMMA_MAX_MIN, make_model

    with pytest.raises(ValueError, match="gamma_max: must be >= 0.05 rad"):
        make_model(0.83, 0.46, params={"gamma_max": 5e-324})
    make_model(0.83, 0.46, params={"gamma_max": GAMMA_MAX_MIN})  # the smallest accepted one builds
