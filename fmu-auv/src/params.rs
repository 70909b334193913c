//! Physical parameters of the Hippocampus (paper Table 1, docs/design.md §4).
//!
//! Hydrodynamic derivatives keep Fossen's (and Table 1's) sign convention: added-mass and damping
//! derivatives are negative, M_A = -diag(X_udot, ...) and D(nu) = -diag(X_|u| |u|, ...). The rigid
//! body inertias are positive: the minus signs of Table 1 are a typo (docs/design.md §4).

use serde::{Deserialize, Serialize};

use crate::AuvError;

/// The shortest sub-step and controller period auv.fmu accepts [s]: shorter ones are refused
/// (in the XML's `min`, by `fmi2SetReal`, in a deserialised state and by `shoal export --set`),
/// because a step's cost grows as 1/period and 1e-300 s would never finish.
pub const MIN_PERIOD: f64 = 1e-6;

/// The longest RK4 sub-step [s]: the plant's fastest modes need 1 ms or less.
pub const MAX_SUBSTEP: f64 = 1e-3;

/// Table 1 plus restoring and actuator geometry. Field names follow Fossen's notation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HippoParams {
    /// Mass m [kg].
    pub m: f64,
    /// Rigid-body inertias about the body axes through the centre of gravity [kg m^2].
    pub ix: f64,
    pub iy: f64,
    pub iz: f64,
    /// Added-mass derivatives [kg] and [kg m^2] (negative).
    pub x_udot: f64,
    pub y_vdot: f64,
    pub z_wdot: f64,
    pub k_pdot: f64,
    pub m_qdot: f64,
    pub n_rdot: f64,
    /// Quadratic damping derivatives [kg/m] and [kg m^2] (negative).
    pub x_uu: f64,
    pub y_vv: f64,
    pub z_ww: f64,
    pub k_pp: f64,
    pub m_qq: f64,
    pub n_rr: f64,
    /// Distance of the centre of buoyancy above the centre of gravity [m].
    pub z_g: f64,
    /// Gravitational acceleration [m/s^2]; weight = buoyancy = m g.
    pub g: f64,
    /// Rotor lever arm h [m] and drag-torque coefficient Cd [m] of the allocation u = Q w.
    pub arm: f64,
    pub c_d: f64,
    /// Thrust limit of each rotor [N], symmetric (the Hippocampus rotors reverse).
    pub rotor_max: f64,
}

impl Default for HippoParams {
    fn default() -> Self {
        Self {
            m: 1.43,
            ix: 0.00241,
            iy: 0.01072,
            iz: 0.01072,
            x_udot: -1.11,
            y_vdot: -2.80,
            z_wdot: -2.80,
            k_pdot: -0.0018,
            m_qdot: -0.0095,
            n_rdot: -0.0095,
            x_uu: -4.56,
            y_vv: -17.36,
            z_ww: -17.36,
            k_pp: -0.0028,
            m_qq: -0.0476,
            n_rr: -0.0476,
            z_g: 0.05,
            g: 9.81,
            arm: 0.0481,
            c_d: 0.0024,
            rotor_max: 2.35,
        }
    }
}

impl HippoParams {
    /// Diagonal of M_RB.
    pub fn m_rb(&self) -> [f64; 6] {
        [self.m, self.m, self.m, self.ix, self.iy, self.iz]
    }

    /// Diagonal of M_A = -diag(X_udot, ...).
    pub fn m_a(&self) -> [f64; 6] {
        [
            -self.x_udot,
            -self.y_vdot,
            -self.z_wdot,
            -self.k_pdot,
            -self.m_qdot,
            -self.n_rdot,
        ]
    }

    /// Diagonal of M = M_RB + M_A.
    pub fn m_total(&self) -> [f64; 6] {
        let (rb, a) = (self.m_rb(), self.m_a());
        std::array::from_fn(|i| rb[i] + a[i])
    }

    /// Positive quadratic damping coefficients d_i, so that D(nu) nu = d_i |nu_i| nu_i.
    pub fn damping(&self) -> [f64; 6] {
        [
            -self.x_uu, -self.y_vv, -self.z_ww, -self.k_pp, -self.m_qq, -self.n_rr,
        ]
    }

    /// Restoring stiffness z_g W [N m].
    pub fn z_g_weight(&self) -> f64 {
        self.z_g * self.m * self.g
    }

    /// Refuses parameters for which the model is not a dissipative mechanical system: a
    /// non-positive mass or inertia would make M indefinite, a positive damping derivative would
    /// inject energy. Named so that an FMU log line points at the offending parameter.
    pub fn validate(&self) -> Result<(), AuvError> {
        let all = [
            ("m", self.m),
            ("Ix", self.ix),
            ("Iy", self.iy),
            ("Iz", self.iz),
            ("X_udot", self.x_udot),
            ("Y_vdot", self.y_vdot),
            ("Z_wdot", self.z_wdot),
            ("K_pdot", self.k_pdot),
            ("M_qdot", self.m_qdot),
            ("N_rdot", self.n_rdot),
            ("X_uu", self.x_uu),
            ("Y_vv", self.y_vv),
            ("Z_ww", self.z_ww),
            ("K_pp", self.k_pp),
            ("M_qq", self.m_qq),
            ("N_rr", self.n_rr),
            ("z_g", self.z_g),
            ("g", self.g),
            ("h", self.arm),
            ("Cd", self.c_d),
            ("rotor_max", self.rotor_max),
        ];
        for (name, value) in all {
            if !value.is_finite() {
                return Err(param(name, value, "must be finite"));
            }
        }
        for (name, value) in [
            ("m", self.m),
            ("Ix", self.ix),
            ("Iy", self.iy),
            ("Iz", self.iz),
        ] {
            if value <= 0.0 {
                return Err(param(
                    name,
                    value,
                    "rigid-body mass and inertias must be > 0",
                ));
            }
        }
        let names = ["X_udot", "Y_vdot", "Z_wdot", "K_pdot", "M_qdot", "N_rdot"];
        for (i, mt) in self.m_total().iter().enumerate() {
            if *mt <= 0.0 {
                return Err(param(
                    names[i],
                    -self.m_a()[i],
                    "makes M = M_RB + M_A non-positive",
                ));
            }
        }
        let names = ["X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr"];
        for (i, d) in self.damping().iter().enumerate() {
            if *d < 0.0 {
                return Err(param(
                    names[i],
                    -d,
                    "damping derivatives must be <= 0 (dissipative)",
                ));
            }
        }
        for (name, value) in [
            ("h", self.arm),
            ("Cd", self.c_d),
            ("rotor_max", self.rotor_max),
        ] {
            if value <= 0.0 {
                return Err(param(
                    name,
                    value,
                    "must be > 0 (allocation must be invertible)",
                ));
            }
        }
        if self.g < 0.0 {
            return Err(param("g", self.g, "must be >= 0"));
        }
        Ok(())
    }
}

fn param(name: &str, value: f64, message: &str) -> AuvError {
    AuvError::Parameter {
        name: name.to_string(),
        value,
        message: message.to_string(),
    }
}
