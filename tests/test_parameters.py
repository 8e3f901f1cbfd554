"""Parameters: Table 1, units through pint, the Hz guard, and every bad-input case."""

import math

import pytest

from maglevsim import ParameterError, Parameters
from maglevsim.units import parse_quantity


def test_table1_values_in_si():
    p = Parameters.paper()
    assert p.m == 150 and p.w_v == 0.2 and p.l_v == 0.5
    assert p.c_0 == pytest.approx(4e-3)
    assert p.K_z == pytest.approx(-215e3)          # -215 N/mm in N/m
    assert p.f_amp == 1500 and p.f_af == 500        # cycles per second
    assert p.tau_s == pytest.approx(5e-5) and p.tau_D == pytest.approx(1.1e-3)
    # plate inertias of docs/model.md
    assert p.I_xx == pytest.approx(150 * 0.2**2 / 12) == pytest.approx(0.5)
    assert p.I_yy == pytest.approx(3.125)


def test_hz_is_cycles_per_second():
    # pint's stock Hz would turn "1500 Hz" into 1500 rad/s; the guard keeps cycles/s everywhere
    assert parse_quantity("f", "1500 Hz", "frequency") == pytest.approx(1500)
    assert parse_quantity("f", "1.5 kHz", "frequency") == pytest.approx(1500)
    assert parse_quantity("f", f"{2 * math.pi * 1500} rad/s", "frequency") == pytest.approx(1500)
    assert parse_quantity("f", "90000 rpm", "frequency") == pytest.approx(1500)
    p = Parameters.from_mapping({"f_amp": "1500 Hz"})
    assert p.w_amp == pytest.approx(2 * math.pi * 1500)


def test_units_converted(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('K_z = "-0.215 N/um"\nm = "0.15 t"\ntau_D = "1100 us"\nK_D = "22 V*ms/V"\n')
    p = Parameters.from_toml(f)
    assert p.K_z == pytest.approx(-215e3)
    assert p.m == pytest.approx(150)
    assert p.tau_D == pytest.approx(1.1e-3)
    assert p.K_D == pytest.approx(0.022)
    # inertias left out follow the new mass as a plate
    assert p.I_xx == pytest.approx(p.m * p.w_v**2 / 12)


def test_toml_round_trip(tmp_path):
    p = Parameters.paper().replace(K_p=7.7, I_xx=0.61, f_af=420.0, K_z=-201e3)
    f = tmp_path / "p.toml"
    p.to_toml(f)
    text = f.read_text()
    assert 'K_z = "-201 N/mm"' in text and 'f_af = "420 Hz"' in text and "#" in text
    assert Parameters.from_toml(f) == p


@pytest.mark.parametrize("text, key, fragment", [
    ('K_zz = "-215 N/mm"', "K_zz", "unknown parameter"),
    ('K_z = "-215"', "K_z", "missing unit"),
    ("K_z = -215", "K_z", "missing unit"),
    ('K_z = "-215 kg"', "K_z", "wrong dimension"),
    ('K_z = "minus 215 N/mm"', "K_z", "cannot read"),
    ('K_z = "nan N/mm"', "K_z", "finite"),
    ('K_z = "inf N/mm"', "K_z", "finite"),
    ('m = "0 kg"', "m", "> 0"),
    ('m = "-3 kg"', "m", "> 0"),
    ('zeta_amp = -0.1', "zeta_amp", ">= 0"),
    ('tau_D = "0 ms"', "tau_D", "> 0"),
    ('tau_s = "-1 ms"', "tau_s", "> 0"),
    ('K_z = "215 N/mm"', "K_z", "< 0"),
    ('K_z = "0 N/mm"', "K_z", "< 0"),
    ("K_p = true", "K_p", "expected"),
])
def test_bad_parameter_files(tmp_path, text, key, fragment):
    f = tmp_path / "bad.toml"
    f.write_text('m = "150 kg"\n' + text + "\n" if not text.startswith("m =") else text + "\n")
    with pytest.raises(ParameterError) as info:
        Parameters.from_toml(f)
    msg = str(info.value)
    assert "\n" not in msg
    assert key in msg and fragment in msg and str(f) in msg


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ParameterError, match="cannot read"):
        Parameters.from_toml(tmp_path / "nope.toml")
    f = tmp_path / "x.toml"
    f.write_text("K_z = = 3")
    with pytest.raises(ParameterError, match="not valid TOML"):
        Parameters.from_toml(f)


def test_direct_construction_validates():
    with pytest.raises(ParameterError, match="K_z"):
        Parameters(K_z=1.0)
    with pytest.raises(ParameterError, match="unknown parameter"):
        Parameters.paper().replace(Kz=1.0)
