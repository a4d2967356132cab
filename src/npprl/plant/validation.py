"""External check: the model against a measured pressurizer insurge transient.

    python -m scripts.plant_validation [--out docs]      (the table of docs/plant-model.md)

The data are the MIT low-pressure pressurizer experiments of S. N. Kim (PhD thesis, MIT,
1984), "Partially Full Insurge" test (thesis section 3.4.2 and Appendix A, Figs. A.1 and A.2),
as digitised in ORNL's TRANSFORM-Library (Modelica), file
``TRANSFORM/Fluid/Volumes/InProgress/Verification/MIT_LowPressure_Experiment/
PartiallyFullInsurge.mo``. A stainless tank (7.625 in inner diameter, 45 in tall, 0.0337 m³,
no heaters, no spray) holds saturated water to 13.9 in at 101 psia; cold water (75 °F) surges
in at 0.27 falling to 0.21 kg/s from t = 22.3 s to 85.8 s, filling it to 34.0 in.

The model is configured as that rig: the PZR volume and level, an RCS node held at the insurge
temperature (no heat sources, a huge metal heat capacity) so that charging enters the
pressurizer as insurge at 23.9 °C, no heaters, spray or letdown, no wall loss (the rig's walls
start at saturation), and the interface condensation coefficient scaled from the plant's
(3 kW/K over a ~3.4 m² interface) to the rig's 0.0295 m² cross-section. The surge mixing
time is the plant's. Nothing is fitted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from npprl.plant import kernel as k
from npprl.plant.params import KGCM2_TO_PA, PlantParams
from npprl.plant.plant import Plant

INCH = 0.0254
TANK_DIAMETER_M = 7.625 * INCH
TANK_HEIGHT_M = 45.0 * INCH
TANK_AREA_M2 = math.pi * TANK_DIAMETER_M**2 / 4.0
TANK_VOLUME_M3 = TANK_AREA_M2 * TANK_HEIGHT_M
LEVEL_START_PCT = 100.0 * 13.9 / 45.0
LEVEL_END_PCT = 100.0 * 34.0 / 45.0
INSURGE_TEMPERATURE_C = (75.0 - 32.0) / 1.8
PLANT_INTERFACE_AREA_M2 = 3.4
"""Interface area the plant's interface condensation coefficient is taken over [m²]."""

FLOW = np.array(
    [
        (0.0, 0.0),
        (22.28437644, 0.0),
        (22.91577121, 0.272367524),
        (31.86942254, 0.266409136),
        (43.06925393, 0.260400477),
        (53.62958548, 0.251100563),
        (61.8038418, 0.24413366),
        (69.79479562, 0.236071427),
        (76.67156336, 0.225544443),
        (81.39570882, 0.217938478),
        (84.60789982, 0.211600851),
        (85.72181909, 0.161960042),
        (85.83104657, 0.0),
        (150.0, 0.0),
    ]
)
"""Insurge mass flow: (time [s], flow [kg/s]), Kim (1984) Fig. A.1."""
PRESSURE = np.array(
    [
        (0.0, 698124.0814),
        (21.6295517, 697730.8655),
        (33.29035873, 720709.582),
        (50.84981993, 753407.5281),
        (70.05180953, 800759.9799),
        (85.36252611, 853598.4594),
        (97.80844989, 823919.9183),
        (108.4607088, 817756.9107),
        (129.5137701, 806094.4734),
        (147.6158298, 797018.9055),
    ]
)
"""Measured pressure: (time [s], pressure [Pa]), Kim (1984) Fig. A.2 (selected points)."""


@dataclass(frozen=True)
class Comparison:
    time_s: NDArray[np.float64]
    measured_pa: NDArray[np.float64]
    model_pa: NDArray[np.float64]
    model_level_end_pct: float

    @property
    def peak_rise_ratio(self) -> float:
        """Model pressure rise at the measured peak over the measured rise."""
        j = int(np.argmax(self.measured_pa))
        rise = self.measured_pa[j] - self.measured_pa[0]
        return float((self.model_pa[j] - self.measured_pa[0]) / rise)


def rig_params() -> PlantParams:
    """The plant's parameters with the rig's geometry and boundary conditions."""
    scale = TANK_AREA_M2 / PLANT_INTERFACE_AREA_M2
    return PlantParams(
        pzr_volume_m3=TANK_VOLUME_M3,
        rcs_volume_m3=1.0,
        metal_heat_capacity_j_per_k=1e12,
        rcp_heat_w=0.0,
        decay_heat_w=0.0,
        heater_proportional_w=0.0,
        heater_backup_w=0.0,
        backup_heaters_on=False,
        charging_max_kg_s=float(FLOW[:, 1].max()),
        letdown_max_kg_s=0.0,
        spray_max_kg_s=0.0,
        spray_bypass_kg_s=0.0,
        rhr_ua_w_per_k=0.0,
        charging_temperature_c=INSURGE_TEMPERATURE_C,
        rcs_loss_ua_w_per_k=0.0,
        pzr_loss_ua_w_per_k=0.0,
        interface_condensation_w_per_k=PlantParams().interface_condensation_w_per_k * scale,
    )


def partially_full_insurge(substeps: int = 10) -> Comparison:
    """Run the rig through the measured insurge; model pressure at the measured times."""
    params = rig_params()
    plant = Plant(1, params=params, substeps=substeps)
    plant.reset(
        level_pct=LEVEL_START_PCT,
        pressure_kgcm2=PRESSURE[0, 1] / KGCM2_TO_PA,
        temperature_c=INSURGE_TEMPERATURE_C,
        devices=[0.0] * 5,
    )
    w_max = params.charging_max_kg_s
    times = [0.0]
    pressures = [float(plant.pressure_kgcm2[0] * KGCM2_TO_PA)]
    for second in range(int(PRESSURE[-1, 0]) + 1):
        # the measured flow, imposed as the charging valve's position for this second
        x = float(np.interp(second + 0.5, FLOW[:, 0], FLOW[:, 1])) / w_max
        state = plant.get_state()
        state.rows[0, k.S_XCH] = x
        state.setpoints[0, 0] = x
        plant.set_state(state)
        plant.step([x, 0.0, 0.0, 0.0, 0.0], seconds=1)
        times.append(second + 1.0)
        pressures.append(float(plant.pressure_kgcm2[0] * KGCM2_TO_PA))
    if not plant.valid[0]:
        raise RuntimeError(f"the rig left the model's validity: {plant.invalid_reason[0]}")
    model = np.interp(PRESSURE[:, 0], times, pressures)
    return Comparison(PRESSURE[:, 0], PRESSURE[:, 1], model, float(plant.level_pct[0]))
