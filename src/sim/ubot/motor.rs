//! A geared permanent-magnet DC motor, seen from the joint it drives.
//!
//! Steady-state armature equation (winding inductance neglected: its time
//! constant L/R is about a millisecond for motors of this size, the same as
//! the control period), with motor torque constant `k` (N m/A, equal to the
//! back-EMF constant in V s/rad), winding resistance `R`, gear ratio `G`
//! and gear efficiency `η`:
//!
//! ```text
//! V = I R + k G ω          (back-EMF at joint rate ω, motor rate G ω)
//! τ = η k G I              (joint torque: the gear passes η of the motor's)
//! ```
//!
//! so the electrical power `V I = I² R + k G I ω` is never less than the
//! mechanical power `τ ω = η k G I ω` when the motor drives the joint: the
//! copper loss `I² R` and the gear loss `(1 − η) k G I ω` are what eq. 21's
//! energy pays beyond the work done on the arms. (The gear is treated with
//! one efficiency both ways; its no-load friction and its self-locking are
//! the joint's, in `sim::ubot::arms`.)

use serde::Deserialize;

use super::error::in_range;
use super::error::UbotError;

/// A motor-and-gearbox pair by its datasheet constants.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DcMotor {
    /// Supply voltage V_supply (V), in [1, 100].
    pub supply_voltage: f64,
    /// The motor's torque constant k (N m/A at the motor shaft; also its
    /// back-EMF constant in V s/rad), in [1e-4, 10].
    pub torque_constant: f64,
    /// Terminal (winding) resistance R (Ω), in [1e-3, 1e3].
    pub resistance: f64,
    /// Gear ratio G (motor turns per joint turn), in [1, 1e4].
    pub gear_ratio: f64,
    /// Gear efficiency η, in [0.05, 1].
    pub efficiency: f64,
}

/// What the motor does for one control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorOutput {
    /// Terminal voltage (V), within ±V_supply.
    pub voltage: f64,
    /// Armature current (A).
    pub current: f64,
    /// Torque at the joint (N m).
    pub torque: f64,
}

impl DcMotor {
    /// `k G`: the back-EMF per joint rate (V s/rad).
    pub fn back_emf_constant(&self) -> f64 {
        self.torque_constant * self.gear_ratio
    }

    /// `η k G`: the joint torque per ampere (N m/A).
    pub fn joint_torque_constant(&self) -> f64 {
        self.efficiency * self.back_emf_constant()
    }

    /// Torque at the joint with the full supply across a stalled motor,
    /// `η k G V_s / R` (N m).
    pub fn stall_torque(&self) -> f64 {
        self.joint_torque_constant() * self.supply_voltage / self.resistance
    }

    /// Joint speed with the full supply and no load, `V_s / (k G)` (rad/s).
    pub fn no_load_speed(&self) -> f64 {
        self.supply_voltage / self.back_emf_constant()
    }

    /// Checks the constants against their physical ranges, naming the
    /// field by its TOML key from `keys` (in field order).
    pub(crate) fn check(&self, keys: [&'static str; 5]) -> Result<(), UbotError> {
        in_range(keys[0], self.supply_voltage, 1.0, 100.0, "V")?;
        in_range(keys[1], self.torque_constant, 1e-4, 10.0, "N m/A")?;
        in_range(keys[2], self.resistance, 1e-3, 1e3, "Ω")?;
        in_range(keys[3], self.gear_ratio, 1.0, 1e4, "")?;
        in_range(keys[4], self.efficiency, 0.05, 1.0, "")
    }

    /// The motor with terminal voltage `voltage` (clamped to the supply).
    pub(crate) fn drive_voltage(&self, voltage: f64, rate: f64) -> MotorOutput {
        let v = voltage.clamp(-self.supply_voltage, self.supply_voltage);
        let current = (v - self.back_emf_constant() * rate) / self.resistance;
        MotorOutput {
            voltage: v,
            current,
            torque: self.joint_torque_constant() * current,
        }
    }

    /// The motor asked for joint torque `torque` by a torque controller
    /// (current control): the voltage that would give it, clamped to the
    /// supply, so the torque saturates at what the supply allows at this
    /// speed (the stall torque at rest, less as back-EMF grows).
    pub(crate) fn drive_torque(&self, torque: f64, rate: f64) -> MotorOutput {
        let current = torque / self.joint_torque_constant();
        self.drive_voltage(
            current * self.resistance + self.back_emf_constant() * rate,
            rate,
        )
    }
}

/// A voltage-controlled motor for one step, as a viscous drive towards a
/// free speed, `τ = c (ω_free − ω)`, so the simulator can apply it
/// implicitly in the new joint rate ω (an explicit back-EMF torque is
/// unstable for the light shoulder-yaw link at dt = 1 ms).
///
/// The voltage law is `V = V₀ − K_d ω` (a PD servo has V₀ = K_p e; an open-
/// loop power command has K_d = 0), clamped to the supply. Decided at the
/// start of the step: unclamped, `c = η kG (kG + K_d) / R` and
/// `ω_free = V₀ / (kG + K_d)`; clamped at ±V_s, `c = η (kG)² / R` and
/// `ω_free = ±V_s / kG`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViscousDrive {
    motor: DcMotor,
    v0: f64,
    kd: f64,
    clamped: Option<f64>,
    /// ω_free (rad/s).
    pub free_speed: f64,
    /// c (N m s/rad).
    pub gain: f64,
}

impl ViscousDrive {
    /// What the motor did over the step, given the joint rate at its end.
    pub fn output(&self, rate: f64) -> MotorOutput {
        let voltage = self.clamped.unwrap_or(self.v0 - self.kd * rate);
        self.motor.drive_voltage(voltage, rate)
    }

    /// The torque the motor puts on the joint at rest, `c ω_free` (N m):
    /// what must exceed the gear's friction for the joint to move.
    pub fn torque_at_rest(&self) -> f64 {
        self.gain * self.free_speed
    }
}

impl DcMotor {
    /// The voltage law `V = v0 − kd ω` at the current rate `rate` as a
    /// [`ViscousDrive`].
    pub(crate) fn viscous(&self, v0: f64, kd: f64, rate: f64) -> ViscousDrive {
        let kg = self.back_emf_constant();
        let r = self.resistance;
        let eta = self.efficiency;
        let v = v0 - kd * rate;
        if v.abs() >= self.supply_voltage {
            let vs = self.supply_voltage.copysign(v);
            ViscousDrive {
                motor: *self,
                v0,
                kd,
                clamped: Some(vs),
                free_speed: vs / kg,
                gain: eta * kg * kg / r,
            }
        } else {
            ViscousDrive {
                motor: *self,
                v0,
                kd,
                clamped: None,
                free_speed: v0 / (kg + kd),
                gain: eta * kg * (kg + kd) / r,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 24 V, k = 24 mN m/A, R = 4.8 Ω, 100:1 lossless: 12 N m stall,
    /// 10 rad/s no load.
    const M: DcMotor = DcMotor {
        supply_voltage: 24.0,
        torque_constant: 0.024,
        resistance: 4.8,
        gear_ratio: 100.0,
        efficiency: 1.0,
    };

    /// The same with a 70% gear.
    const LOSSY: DcMotor = DcMotor {
        efficiency: 0.7,
        ..M
    };

    #[test]
    fn datasheet_points_are_reproduced() {
        assert!((M.stall_torque() - 12.0).abs() < 1e-9);
        assert!((M.no_load_speed() - 10.0).abs() < 1e-9);
        let stall = M.drive_voltage(24.0, 0.0);
        assert!((stall.torque - 12.0).abs() < 1e-9);
        assert!((stall.current - 5.0).abs() < 1e-12);
        let free = M.drive_voltage(30.0, 10.0);
        assert!(free.torque.abs() < 1e-9 && free.current.abs() < 1e-9);
        // Halfway along the linear torque-speed line.
        assert!((M.drive_voltage(24.0, 5.0).torque - 6.0).abs() < 1e-9);
        // The gear passes 70% of the torque at the same current.
        assert!((LOSSY.drive_voltage(24.0, 0.0).torque - 8.4).abs() < 1e-9);
    }

    /// The viscous form gives the same torque as the voltage law evaluated
    /// directly, clamped or not, with and without gear losses.
    #[test]
    fn viscous_drive_matches_voltage_law() {
        for m in [M, LOSSY] {
            for &(v0, kd, w0, w1) in &[
                (5.0, 2.0, 1.0, 1.5),
                (40.0, 0.0, 0.0, 2.0),
                (-3.0, 1.0, -30.0, -29.0),
            ] {
                let d = m.viscous(v0, kd, w0);
                let direct = if (v0 - kd * w0).abs() >= 24.0 {
                    m.drive_voltage((v0 - kd * w0).clamp(-24.0, 24.0), w1)
                } else {
                    m.drive_voltage(v0 - kd * w1, w1)
                };
                assert!((d.gain * (d.free_speed - w1) - direct.torque).abs() < 1e-9);
                assert!((d.output(w1).torque - direct.torque).abs() < 1e-12);
                assert!(
                    (d.torque_at_rest() - d.output(0.0).torque).abs() < 1e-9 || d.clamped.is_some()
                );
            }
        }
    }

    #[test]
    fn torque_control_saturates_with_back_emf() {
        let out = M.drive_torque(100.0, 5.0);
        assert!((out.voltage - 24.0).abs() < 1e-12);
        assert!((out.torque - 6.0).abs() < 1e-9);
        let small = LOSSY.drive_torque(2.0, -3.0);
        assert!((small.torque - 2.0).abs() < 1e-9);
    }

    /// `V I = I² R + τ ω / η`: the supply pays the copper loss and the gear
    /// loss on top of the joint's mechanical power.
    #[test]
    fn electrical_power_covers_copper_gear_and_mechanical_power() {
        for m in [M, LOSSY] {
            for &(v, w) in &[(24.0, 3.0), (-9.6, 7.0), (4.8, -12.0), (16.8, 0.0)] {
                let o = m.drive_voltage(v, w);
                let copper = o.current * o.current * m.resistance;
                let power = o.voltage * o.current;
                assert!((power - (copper + o.torque * w / m.efficiency)).abs() < 1e-9);
                if o.torque * w >= 0.0 {
                    assert!(power >= o.torque * w);
                }
            }
        }
    }
}
