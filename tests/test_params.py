import math

import pytest

from mavhexa.core.model.motors import HEXA_PLUS, frame_motors
from mavhexa.core.model.rotors import hover_speed_rad_s
from mavhexa.core.params import Airframe, Config, ConfigError
from mavhexa.shell.configfile import load_config


def test_table1_derived_constants():
    a = Airframe()
    assert a.kt_n_per_rad2_s2 == pytest.approx(3.0116e-5, rel=1e-4)
    assert a.kq_nm_per_rad2_s2 == pytest.approx(3.2130e-7, rel=1e-4)
    assert hover_speed_rad_s(a) == pytest.approx(465.9, abs=0.05)
    assert a.mass_kg * a.gravity_m_s2 / 6 == pytest.approx(6.537, abs=1e-3)


def test_the_frame_is_chosen_by_ardupilots_numbers(tmp_path):
    assert (Airframe().frame_class, Airframe().frame_type) == (2, 0) and Airframe().motors == HEXA_PLUS
    f = tmp_path / "c.toml"
    f.write_text("[airframe]\nframe_class = 1\nframe_type = 1\n")
    a = load_config(f).airframe
    assert a.motors == frame_motors(1, 1) and len(a.motors) == 4


def test_toml_overrides_field_by_field(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[airframe]\nmass_kg = 4.5\n[smc.z]\nk = 6\n[sim]\nmodel = 'paper'\n")
    c = load_config(f)
    assert c.airframe.mass_kg == 4.5 and c.airframe.arm_m == 0.36
    assert c.smc.z.k == 6.0 and c.smc.z.lam == Config().smc.z.lam
    assert c.sim.model == "paper"


@pytest.mark.parametrize("text, words", [
    ("[airframe]\nmas_kg = 4\n", ["airframe.mas_kg", "mass_kg"]),
    ("[airframe]\nmass_kg = -1\n", ["airframe.mass_kg", "[0.1, 100.0] kg"]),
    ("[airframe]\nmass_kg = 'heavy'\n", ["airframe.mass_kg", "number"]),
    ("[airframe]\nmass_kg = nan\n", ["airframe.mass_kg", "finite"]),
    ("[sim]\nmodel = 'exact'\n", ["sim.model", "'full', 'paper'"]),
    ("[smc.roll]\nlam = 1e9\n", ["smc.roll.lam", "[0.0, 1000.0]"]),
    ("[[environment.disturbances]]\nkind = 'step'\nvector_ned = [1, 2]\n",
     ["environment.disturbances[0].vector_ned", "3 finite numbers"]),
    ("[environment]\nwind_speed_m_s = 500\n", ["environment.wind_speed_m_s", "[0.0, 50.0] m/s"]),
    ("airframe = 3\n", ["airframe", "table"]),
    ("[airframe]\nframe_class = 4\n", ["airframe.frame_class = 4", "frame_type = 0", "1/0 QUAD/PLUS",
                                        "3/1 OCTA/X"]),
    ("[airframe]\nframe_type = 20\n", ["airframe.frame_type", "[0, 19]"]),
    ("[airframe\n", ["not valid TOML"]),
])
def test_bad_config_names_key_and_range(tmp_path, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(f)
    for w in words:
        assert w in str(err.value)
    assert str(f) in str(err.value)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


def test_construction_validates():
    with pytest.raises(ConfigError, match="mass_kg"):
        Airframe(mass_kg=math.inf)
    with pytest.raises(ConfigError, match="ixx_kg_m2"):
        Airframe().replace(ixx_kg_m2=0.0)
