"""Each physical sub-model of the kernel on its own, against a reference: IF97 (CoolProp)
properties where water is involved, the stated law otherwise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from npprl.plant import PlantParams
from npprl.plant import kernel as k
from npprl.plant import params as pp
from npprl.plant.water import library, tables

KG = pp.KGCM2_TO_PA
PAR = pp.params_matrix([PlantParams()])[0]
V150 = 1.0 / library("D", temperature_c=150.0, quality=0.0)


@pytest.fixture(scope="module")
def tb() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = tables()
    return t.liquid, t.saturation, t.grid


def _row(**devices: float) -> np.ndarray:
    row = np.zeros(k.N_STATE)
    row[k.S_TR] = 120.0
    for name, value in devices.items():
        row[getattr(k, f"S_X{name.upper()}")] = value
    return row


def test_boundary_flows_follow_their_laws() -> None:
    base = PlantParams()
    p_ref = base.letdown_ref_pressure_kgcm2 * KG
    row = _row(ch=0.5, ld=1.0, ht=0.5, hx=0.25, sp=0.5)
    w_ch, w_ld, w_sp, q_rhr, q_loss, q_heat, q_pzr = k.boundary_flows(row, PAR, p_ref, 200.0)
    assert w_ch == pytest.approx(0.5 * base.charging_max_kg_s)
    assert w_ld == pytest.approx(base.letdown_max_kg_s)  # full letdown at the reference
    assert w_sp == pytest.approx(0.5 * base.spray_max_kg_s + base.spray_bypass_kg_s)
    assert q_rhr == pytest.approx(0.25 * base.rhr_ua_w_per_k * (120.0 - base.ccw_temperature_c))
    assert q_loss == pytest.approx(base.rcs_loss_ua_w_per_k * (120.0 - base.ambient_temperature_c))
    assert q_heat == pytest.approx(0.5 * (base.heater_proportional_w + base.heater_backup_w))
    assert q_pzr == pytest.approx(base.pzr_loss_ua_w_per_k * (200.0 - base.ambient_temperature_c))
    # letdown goes as the square root of the drop to the VCT
    p_vct = base.vct_pressure_kgcm2 * KG
    p = p_vct + 0.25 * (p_ref - p_vct)
    assert k.boundary_flows(row, PAR, p, 200.0)[1] == pytest.approx(0.5 * base.letdown_max_kg_s)
    assert k.boundary_flows(row, PAR, 0.5 * p_vct, 200.0)[1] == 0.0


def test_rcs_node_conserves_mass_and_energy_with_if97_water(tb: tuple) -> None:
    """Heat the RCS for 10 s with no flows: its water expands into the PZR (insurge at the
    RCS enthalpy). IF97 liquid at the new temperature holds the mass and energy that went in
    (to the tables' interpolation error)."""
    liq, _, g = tb
    base = PlantParams()
    tr, dt, q = 150.0, 10.0, 20e6
    p = 25.0 * KG
    v0 = 1.0 / library("D", temperature_c=tr, quality=0.0)
    u0 = library("U", temperature_c=tr, quality=0.0)
    h_r = u0 + p * v0
    t_new, surge = k.rcs_node(
        liq, g, base.rcs_volume_m3, base.metal_heat_capacity_j_per_k, tr, u0, v0, 0.0,
        (h_r, h_r, h_r), 0.0, q * dt,
    )  # fmt: skip
    assert t_new > tr and surge > 0.0
    m0 = base.rcs_volume_m3 / v0
    v1 = 1.0 / library("D", temperature_c=t_new, quality=0.0)
    u1 = library("U", temperature_c=t_new, quality=0.0)
    m1 = base.rcs_volume_m3 / v1
    assert m1 + surge == pytest.approx(m0, rel=1e-6)
    before = m0 * u0 + base.metal_heat_capacity_j_per_k * tr + q * dt
    after = m1 * u1 + base.metal_heat_capacity_j_per_k * t_new + surge * h_r
    assert after == pytest.approx(before, rel=1e-7)


def test_surge_region_mixes_with_its_time_constant_and_keeps_its_enthalpy(tb: tuple) -> None:
    liq, _, g = tb
    p, dt, tau = 25.0 * KG, 1.0, 1800.0
    h_r = _h(150.0, p)
    h_s = _h(120.0, p)
    ms_new, ts_new, vs_new, m_mix, e_mix = k.surge_region(
        liq, g, p, dt, tau, 150.0, V150, 120.0, 1000.0, 10.0, 0.0, (h_s, h_r), 0.0
    )
    total = 1000.0 * h_s + 10.0 * h_r
    assert m_mix == pytest.approx(1010.0 * (1.0 - math.exp(-dt / tau)), rel=1e-12)
    assert ms_new + m_mix == pytest.approx(1010.0, rel=1e-12)
    h_mix = total / 1010.0
    assert e_mix == pytest.approx(m_mix * h_mix, rel=1e-12)
    # the mixed temperature: where IF97's liquid (saturated at T, the model's liquid) has
    # that enthalpy at p
    lo, hi = 100.0, 160.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _h(mid, p) < h_mix else (lo, mid)
    assert ts_new == pytest.approx(lo, abs=1e-3)
    assert vs_new == pytest.approx(1.0 / library("D", temperature_c=ts_new, quality=0.0), rel=1e-4)
    # an emptied region hands over what it holds
    out = k.surge_region(liq, g, p, dt, tau, 150.0, V150, 120.0, 5.0, 0.0, 5.0, (h_s, h_r), 0.0)
    assert out[0] == 0.0 and out[3] == pytest.approx(0.0) and out[4] == pytest.approx(0.0)


def _h(t: float, p: float) -> float:
    """The model's liquid enthalpy u + p v, with IF97's saturated liquid at t [°C]."""
    return library("U", temperature_c=t, quality=0.0) + p / library(
        "D", temperature_c=t, quality=0.0
    )


def test_condensation_on_spray_and_interface_uses_the_latent_heat() -> None:
    p = 25.0 * KG
    hf = library("H", pressure_pa=p, quality=0.0)
    hg = library("H", pressure_pa=p, quality=1.0)
    hr = library("H", temperature_c=120.0, pressure_pa=p)
    hfg = hg - hf
    w = k.condensation_rate(3.0, hf, hr, hfg, 0.0, 0.0, 0.0)
    assert w == pytest.approx(3.0 * (hf - hr) / hfg)  # spray heated to saturation
    assert k.condensation_rate(0.0, hf, hr, hfg, 5e4, 3e3, 2.0) == pytest.approx(
        (5e4 + 3e3 * 2.0) / hfg
    )
    assert k.condensation_rate(0.0, hf, hr, hfg, 0.0, 3e3, -2.0) == 0.0  # superheated liquid


@pytest.mark.parametrize("quality", [0.02, 0.2])
def test_an_equilibrium_flash_lands_on_if97_saturation(tb: tuple, quality: float) -> None:
    """A saturated two-phase zone built from IF97 at 25 kg/cm² (mass, internal energy,
    volume): the zone's pressure solve gives back that pressure and vapor mass."""
    liq, sat, g = tb
    p0 = 25.0 * KG
    vf = 1.0 / library("D", pressure_pa=p0, quality=0.0)
    vg = 1.0 / library("D", pressure_pa=p0, quality=1.0)
    uf = library("U", pressure_pa=p0, quality=0.0)
    ug = library("U", pressure_pa=p0, quality=1.0)
    tsat = library("T", pressure_pa=p0, quality=0.0) - 273.15
    mz = 10_000.0
    mg = quality * mz
    zone = (mz, mz * uf + mg * (ug - uf), mz * vf + mg * (vg - vf))
    code, p, tu, mg_new = k.zone_pressure(sat, liq, g, 37.0, zone, mg, p0 * 0.99, tsat, tsat, 0.0)
    assert code == k.INVALID_NONE
    assert p == pytest.approx(p0, rel=2e-4)
    assert mg_new == pytest.approx(mg, rel=2e-3)
    assert tu == pytest.approx(tsat, abs=0.05)


def test_validity_names_what_left_the_model(tb: tuple) -> None:
    _, sat, g = tb
    ok = k.validity(sat, g, 37.0, 25.0 * KG, 150.0, 100.0)
    assert ok == k.INVALID_NONE
    assert k.validity(sat, g, 37.0, 0.5 * KG, 150.0, 100.0) == k.INVALID_PRESSURE
    assert k.validity(sat, g, 37.0, 25.0 * KG, 340.0, 100.0) == k.INVALID_TEMPERATURE
    vg = 1.0 / library("D", pressure_pa=25.0 * KG, quality=1.0)
    full_of_steam = 37.0 / vg  # the vapor fills the PZR: no liquid left
    assert k.validity(sat, g, 37.0, 25.0 * KG, 150.0, full_of_steam) == k.INVALID_PZR_EMPTY
