"""Physical scales (`physical:`): the units of figures and exports, and the parameters they derive."""

from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

from .common import _Strict, field_error


class PhysicalSpec(_Strict):
    """The physical quantities the paper leaves unstated, from which dimensionless parameters
    are derived and in which figures, exports and /parameters give physical units
    (worker/study/units.py, docs/model.md "Physical units"). The model is dimensionless in
    t = w_n tau (w_n^2 = k_sp / m_eq) and x = X / D0: D0 and w_n fix every unit. Give D0 and
    either omega_n_hz or mesh_stiffness_N_per_um with equivalent_mass_kg (w_n = sqrt(k/m)).
    Optional, each deriving model parameters (which `params` and the scan must then leave
    alone): input_speed_rpm (the sun's speed, ring fixed) -> omega; load_N (mean mesh force
    per planet) or input_torque_Nm (on the sun) -> F1 = F2 = load / (k_sp D0); backlash_um
    (half backlash) -> D1 = D2 = backlash / D0."""

    D0_um: float = Field(gt=0, le=1e4, description="displacement scale D0 in micrometres (x = X / D0)")
    omega_n_hz: float | None = Field(default=None, gt=0, le=1e7, description="natural frequency f_n = w_n / 2 pi "
                                     "in Hz (or mesh_stiffness_N_per_um with equivalent_mass_kg)")
    mesh_stiffness_N_per_um: float | None = Field(default=None, gt=0, le=1e6, description="mean sun-planet mesh "
                                                  "stiffness k_sp in N/um")
    equivalent_mass_kg: float | None = Field(default=None, gt=0, le=1e6, description="equivalent mass m_eq in kg "
                                             "(the paper's Sect. 2.4)")
    input_speed_rpm: float | None = Field(default=None, gt=0, le=1e6, description="sun speed in rpm, ring fixed: "
                                          "derives omega = 2 pi f_mesh / w_n")
    load_N: float | None = Field(default=None, gt=0, le=1e9, description="mean mesh force per planet in N: "
                                 "derives F1 = F2 = load / (k_sp D0)")
    input_torque_Nm: float | None = Field(default=None, gt=0, le=1e9, description="torque on the sun in N m: the "
                                          "load is torque / (sun base radius x planets)")
    backlash_um: float | None = Field(default=None, ge=0, le=1e4, description="half backlash in micrometres: "
                                      "derives D1 = D2 = backlash / D0")

    @model_validator(mode="after")
    def _one_time_scale(self) -> "PhysicalSpec":
        pair = (self.mesh_stiffness_N_per_um, self.equivalent_mass_kg)
        if self.omega_n_hz is None and None in pair:
            raise field_error("PhysicalSpec", ("omega_n_hz",), "give omega_n_hz, or mesh_stiffness_N_per_um and "
                              "equivalent_mass_kg (w_n = sqrt(k / m))")
        if self.omega_n_hz is not None and None not in pair:
            raise field_error("PhysicalSpec", ("omega_n_hz",), "give omega_n_hz or the stiffness and the mass, not "
                              "both (they fix w_n twice)", self.omega_n_hz)
        if self.load_N is not None and self.input_torque_Nm is not None:
            raise field_error("PhysicalSpec", ("load_N",), "give load_N or input_torque_Nm, not both", self.load_N)
        if (self.load_N is not None or self.input_torque_Nm is not None) and self.mesh_stiffness_N_per_um is None:
            raise field_error("PhysicalSpec", ("mesh_stiffness_N_per_um",), "a load in N needs the mesh stiffness "
                              "(F = load / (k_sp D0))")
        return self

    @property
    def omega_n(self) -> float:
        """w_n in rad/s."""
        if self.omega_n_hz is not None:
            return 2 * np.pi * self.omega_n_hz
        assert self.mesh_stiffness_N_per_um is not None and self.equivalent_mass_kg is not None  # validated
        return float(np.sqrt(self.mesh_stiffness_N_per_um * 1e6 / self.equivalent_mass_kg))
