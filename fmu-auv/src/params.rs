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

fmu_core::parameters! {
    /// Table 1 plus restoring and actuator geometry. Field names follow Fossen's notation; each
    /// field is also an auv.fmu parameter, declared here once with its FMI name, unit and
    /// description.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct HippoParams;
    /// auv.fmu's handles on the [`HippoParams`] parameters.
    #[derive(Debug, Clone, Copy, Serialize, Deserialize)]
    pub struct HippoVars;
    {
        /// Mass m [kg].
        m: f64 = 1.43, "m", "kg", "mass";
        /// Rigid-body roll inertia about the body x axis through the centre of gravity [kg m^2].
        ix: f64 = 0.00241, "Ix", "kg.m2", "rigid-body roll inertia (Table 1 prints it negative: a typo)";
        /// Rigid-body pitch inertia [kg m^2].
        iy: f64 = 0.01072, "Iy", "kg.m2", "rigid-body pitch inertia";
        /// Rigid-body yaw inertia [kg m^2].
        iz: f64 = 0.01072, "Iz", "kg.m2", "rigid-body yaw inertia";
        /// Added-mass derivative in surge [kg] (negative).
        x_udot: f64 = -1.11, "X_udot", "kg", "added mass in surge (negative, M_A = -diag(...))";
        /// Added-mass derivative in sway [kg] (negative).
        y_vdot: f64 = -2.80, "Y_vdot", "kg", "added mass in sway";
        /// Added-mass derivative in heave [kg] (negative).
        z_wdot: f64 = -2.80, "Z_wdot", "kg", "added mass in heave";
        /// Added-inertia derivative in roll [kg m^2] (negative).
        k_pdot: f64 = -0.0018, "K_pdot", "kg.m2", "added inertia in roll";
        /// Added-inertia derivative in pitch [kg m^2] (negative).
        m_qdot: f64 = -0.0095, "M_qdot", "kg.m2", "added inertia in pitch";
        /// Added-inertia derivative in yaw [kg m^2] (negative).
        n_rdot: f64 = -0.0095, "N_rdot", "kg.m2", "added inertia in yaw";
        /// Quadratic surge damping derivative X_|u| [kg/m] (negative).
        x_uu: f64 = -4.56, "X_uu", "kg/m", "quadratic surge damping X_|u| (negative)";
        /// Quadratic sway damping derivative Y_|v| [kg/m] (negative).
        y_vv: f64 = -17.36, "Y_vv", "kg/m", "quadratic sway damping Y_|v|";
        /// Quadratic heave damping derivative Z_|w| [kg/m] (negative).
        z_ww: f64 = -17.36, "Z_ww", "kg/m", "quadratic heave damping Z_|w|";
        /// Quadratic roll damping derivative K_|p| [kg m^2] (negative).
        k_pp: f64 = -0.0028, "K_pp", "kg.m2", "quadratic roll damping K_|p|";
        /// Quadratic pitch damping derivative M_|q| [kg m^2] (negative).
        m_qq: f64 = -0.0476, "M_qq", "kg.m2", "quadratic pitch damping M_|q|";
        /// Quadratic yaw damping derivative N_|r| [kg m^2] (negative).
        n_rr: f64 = -0.0476, "N_rr", "kg.m2", "quadratic yaw damping N_|r|";
        /// Distance of the centre of buoyancy above the centre of gravity [m].
        z_g: f64 = 0.05, "z_g", "m", "centre of buoyancy above the centre of gravity (W = B)";
        /// Gravitational acceleration [m/s^2]; weight = buoyancy = m g.
        g: f64 = 9.81, "g", "m/s2", "gravitational acceleration";
        /// Rotor lever arm h [m] of the allocation u = Q w.
        arm: f64 = 0.0481, "h", "m", "rotor lever arm of the allocation u = Q w";
        /// Rotor drag-torque coefficient Cd [m] of the allocation.
        c_d: f64 = 0.0024, "Cd", "m", "rotor drag-torque coefficient of the allocation";
        /// Thrust limit of each rotor [N], symmetric (the Hippocampus rotors reverse).
        rotor_max: f64 = 2.35, "rotor_max", "N", "thrust limit of each of the four rotors (|f| <= 4 rotor_max)";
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
        for (name, value) in self.named() {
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
