"""Parameter sets: presets, overrides from dict/TOML/CLI strings, validation messages."""
import math
import tomllib

import pytest

from jetocp import ParameterError, default, preset, thesis
from jetocp.params import field_specs, numeric_names


def test_thesis_preset_is_the_dissertation():
    p = thesis()
    # Table 6.1 / Table 6.7 / App. B values, exactly
    assert (p.jetpack.m_dry, p.jetpack.kappa, p.jetpack.D1, p.jetpack.D2) == (77, 1.1, 0.10, 0.05)
    assert (p.hydraulics.L, p.hydraulics.f, p.hydraulics.K_minor, p.hydraulics.eta) == (15, 0.02, 0.2, 0.8)
    assert (p.env.rho, p.env.g, p.env.nu, p.env.rho_air) == (1000, 9.81, 1.01e-6, 1.23)
    assert (p.auv.m, p.auv.A_p, p.auv.A_A, p.auv.A_AL, p.auv.C_DA, p.auv.C_DAL) == (120, 0.0094, 0.0707, 0.6, 0.7, 0.83)
    assert math.isclose(math.degrees(p.jetpack.psi), 20.0)
    assert p.model.exit_area == "thesis" and p.model.friction == "fixed" and p.model.drag == "human"
    assert p.model.propeller == "eq4_10"


def test_default_is_consistent():
    p = default()
    assert p.model.exit_area == "consistent" and p.jetpack.n_nozzles == 2


def test_override_forms_agree():
    a = thesis().override({"jetpack": {"m_dry": 90}})
    b = thesis().override({"jetpack.m_dry": 90})
    c = thesis().override(["jetpack.m_dry=90"])
    d = thesis().override(tomllib.loads("[jetpack]\nm_dry = 90\n"))
    assert a == b == c == d and a.jetpack.m_dry == 90


def test_degree_keys():
    p = default().override(["jetpack.psi_deg=30"])
    assert math.isclose(p.jetpack.psi, math.radians(30))


def test_vector_order_matches_names():
    p = thesis()
    v = p.vector()
    names = numeric_names()
    assert len(v) == len(names)
    for i, n in enumerate(names):
        assert v[i] == float(p.get(n))


def test_every_field_documented():
    for spec in field_specs():
        assert spec["doc"], spec["key"]
        assert spec["unit"], spec["key"]
        if spec["kind"] in ("float", "int"):
            assert spec["lo"] < spec["hi"], spec["key"]
        # the default value of every field passes its own validation
        default().override({spec["key"]: spec["default"]})


@pytest.mark.parametrize("override, words", [
    ({"jetpack.D1": -0.1}, ["jetpack.D1", "-0.1", "(0, 1] m"]),
    ({"jetpack.D1": 0.0}, ["jetpack.D1", "0", "(0, 1] m"]),
    ({"jetpack.D2": 0.12}, ["jetpack.D2", "0.12", "smaller than jetpack.D1"]),
    ({"jetpack.D2": 0.10}, ["jetpack.D2", "smaller than jetpack.D1"]),
    ({"jetpack.kappa": 0.9}, ["jetpack.kappa", "0.9", "[1, 1.3]"]),
    ({"jetpack.kappa": 1.31}, ["jetpack.kappa", "1.31", "[1, 1.3]"]),
    ({"jetpack.m_dry": float("nan")}, ["jetpack.m_dry", "nan", "finite"]),
    ({"env.g": float("inf")}, ["env.g", "inf", "finite"]),
    ({"jetpack.m_dry": "heavy"}, ["jetpack.m_dry", "heavy", "wrong type"]),
    ({"jetpack.m_dry": True}, ["jetpack.m_dry", "wrong type"]),
    ({"jetpack.n_nozzles": 2.5}, ["jetpack.n_nozzles", "integer"]),
    ({"model.friction": "moody"}, ["model.friction", "moody", "colebrook"]),
    ({"model.intake_velocity_head": 1}, ["model.intake_velocity_head", "true or false"]),
    ({"jetpack.mdry": 80}, ["jetpack.mdry", "did you mean 'jetpack.m_dry'"]),
    ({"pilot.m_dry": 80}, ["pilot.m_dry", "did you mean 'jetpack.m_dry'"]),
    ({"pilot": {"m_dry": 80}}, ["pilot", "section", "env, jetpack"]),
])
def test_bad_values_name_field_value_and_range(override, words):
    with pytest.raises(ParameterError) as exc:
        default().override(override)
    msg = str(exc.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_unknown_preset():
    with pytest.raises(ParameterError, match="'thesis', 'default'"):
        preset("simulink")
