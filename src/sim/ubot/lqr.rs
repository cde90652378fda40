//! The balancer: a discrete-time LQR for the wheels, from the robot's
//! sagittal-plane model linearized about upright.
//!
//! Planar two-wheeled inverted pendulum (everything above the axle is one
//! rigid body of mass M, centre of mass l above the axle, inertia I_b about
//! it; both wheels together have mass m_w, axle inertia J_w, radius r).
//! With q = [θ, φ] (absolute wheel angle, body pitch forward) and τ the
//! total wheel torque (acting on the wheels, reacting on the body), the
//! Lagrangian linearized at φ = 0 is
//!
//! ```text
//! [(m_w + M) r² + J_w   M l r        ] q̈ = [0      ] q + [ 1] τ
//! [M l r                M l² + I_b   ]      [0  M g l]     [−1]
//! ```
//!
//! The state s = [φ, φ̇, θ, θ̇] is discretized exactly for a zero-order hold
//! over one control period (the matrix exponential of the augmented
//! [[A, B], [0, 0]]), and the discrete algebraic Riccati equation
//! `P = Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA` is solved by the structure-
//! preserving doubling algorithm (quadratically convergent), giving
//! τ = −K s with K = (R + BᵀPB)⁻¹ BᵀPA.

use nalgebra::{Matrix4, RowVector4, SMatrix, Vector4};

/// Why the gains could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    #[error("the planar model is not physical: {0}")]
    Model(String),
    #[error("the Riccati iteration hit a singular matrix")]
    Singular,
    #[error("the Riccati iteration did not converge in {0} doublings")]
    NoConvergence(usize),
    #[error("the closed loop is unstable (spectral radius {0})")]
    Unstable(f64),
}

/// The sagittal-plane model the balancer is designed for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarModel {
    /// Mass above the axle, M (kg).
    pub body_mass: f64,
    /// Height of its centre of mass above the axle, l (m).
    pub com_height: f64,
    /// Its pitch inertia about its centre of mass, I_b (kg m²).
    pub body_inertia: f64,
    /// Both wheels' mass, m_w (kg).
    pub wheel_mass: f64,
    /// Both wheels' inertia about the axle, J_w (kg m²).
    pub wheel_inertia: f64,
    /// Wheel radius, r (m).
    pub wheel_radius: f64,
    /// Gravity, g (m/s²).
    pub gravity: f64,
}

impl PlanarModel {
    /// Continuous-time A (4×4) and B (4×1) for s = [φ, φ̇, θ, θ̇].
    pub fn linearize(&self) -> Result<(Matrix4<f64>, Vector4<f64>), LqrError> {
        let PlanarModel {
            body_mass: m,
            com_height: l,
            body_inertia: ib,
            wheel_mass: mw,
            wheel_inertia: jw,
            wheel_radius: r,
            gravity: g,
        } = *self;
        let all = [m, l, ib, mw, jw, r, g];
        if all.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(LqrError::Model(format!("{self:?}")));
        }
        let a = (mw + m) * r * r + jw;
        let b = m * l * r;
        let c = m * l * l + ib;
        let det = a * c - b * b;
        // Inverse of the mass matrix [[a, b], [b, c]] (θ row first).
        let (i11, i12, i22) = (c / det, -b / det, a / det);
        let mgl = m * g * l;
        // θ̈ = i11·(τ) + i12·(Mgl φ − τ);  φ̈ = i12·τ + i22·(Mgl φ − τ).
        let theta_phi = i12 * mgl;
        let theta_tau = i11 - i12;
        let phi_phi = i22 * mgl;
        let phi_tau = i12 - i22;
        let a_mat = Matrix4::new(
            0.0, 1.0, 0.0, 0.0, //
            phi_phi, 0.0, 0.0, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            theta_phi, 0.0, 0.0, 0.0,
        );
        let b_vec = Vector4::new(0.0, phi_tau, 0.0, theta_tau);
        Ok((a_mat, b_vec))
    }
}

/// Exact zero-order-hold discretization over `dt`.
pub fn discretize(a: &Matrix4<f64>, b: &Vector4<f64>, dt: f64) -> (Matrix4<f64>, Vector4<f64>) {
    let mut m = SMatrix::<f64, 5, 5>::zeros();
    m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(a * dt));
    m.fixed_view_mut::<4, 1>(0, 4).copy_from(&(b * dt));
    let e = m.exp();
    (
        e.fixed_view::<4, 4>(0, 0).into_owned(),
        e.fixed_view::<4, 1>(0, 4).into_owned(),
    )
}

/// Solves the discrete algebraic Riccati equation for a single input by
/// structure-preserving doubling (Chu, Fan, Lin 2005).
pub fn dare(
    a: &Matrix4<f64>,
    b: &Vector4<f64>,
    q: &Matrix4<f64>,
    r: f64,
) -> Result<Matrix4<f64>, LqrError> {
    const MAX_DOUBLINGS: usize = 100;
    let eye = Matrix4::identity();
    let mut ak = *a;
    let mut gk = b * b.transpose() / r;
    let mut hk = *q;
    for _ in 0..MAX_DOUBLINGS {
        let w = (eye + gk * hk).try_inverse().ok_or(LqrError::Singular)?;
        let a_next = ak * w * ak;
        let g_next = gk + ak * w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w * ak;
        let change = (h_next - hk).norm() / h_next.norm().max(1e-300);
        ak = a_next;
        gk = (g_next + g_next.transpose()) / 2.0;
        hk = (h_next + h_next.transpose()) / 2.0;
        if change < 1e-14 {
            return Ok(hk);
        }
    }
    Err(LqrError::NoConvergence(MAX_DOUBLINGS))
}

/// Discrete LQR gains and the closed loop they give.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr {
    /// τ = −K s.
    pub gain: RowVector4<f64>,
    /// Largest |eigenvalue| of A_d − B_d K (< 1: stable).
    pub spectral_radius: f64,
}

impl Lqr {
    /// Gains for `model` at control period `dt`, state weights `q`
    /// (diagonal, for [φ, φ̇, θ, θ̇]) and torque weight `r`; refuses a
    /// closed loop that is not asymptotically stable.
    pub fn design(model: &PlanarModel, dt: f64, q: [f64; 4], r: f64) -> Result<Self, LqrError> {
        if !dt.is_finite() || dt <= 0.0 || !r.is_finite() || r <= 0.0 {
            return Err(LqrError::Model(format!("dt {dt}, r {r}")));
        }
        if q.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(LqrError::Model(format!("state weights {q:?}")));
        }
        let (a, b) = model.linearize()?;
        let (ad, bd) = discretize(&a, &b, dt);
        let qm = Matrix4::from_diagonal(&Vector4::from(q));
        let p = dare(&ad, &bd, &qm, r)?;
        let denom = r + (bd.transpose() * p * bd)[0];
        let gain = (bd.transpose() * p * ad) / denom;
        let closed = ad - bd * gain;
        let spectral_radius = closed
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        if !spectral_radius.is_finite() || spectral_radius >= 1.0 {
            return Err(LqrError::Unstable(spectral_radius));
        }
        Ok(Self {
            gain,
            spectral_radius,
        })
    }

    /// The commanded total wheel torque for state s = [φ, φ̇, θ, θ̇].
    pub fn torque(&self, state: [f64; 4]) -> f64 {
        -(self.gain * Vector4::from(state))[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ubot_like() -> PlanarModel {
        PlanarModel {
            body_mass: 16.6,
            com_height: 0.25,
            body_inertia: 0.35,
            wheel_mass: 2.4,
            wheel_inertia: 0.012,
            wheel_radius: 0.1,
            gravity: 9.81,
        }
    }

    /// Against the scalar DARE's closed form: p solves
    /// b² p² + (r − a² r − q b²) p − q r = 0 (the positive root).
    #[test]
    fn doubling_matches_scalar_closed_form() {
        let (a, b, q, r) = (1.05_f64, 0.3_f64, 2.0_f64, 0.5_f64);
        let qa = b * b;
        let qb = r - a * a * r - q * b * b;
        let qc = -q * r;
        let p_exact = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        // Embed the scalar system as the first state of a 4-state one with
        // three decoupled stable states.
        let am = Matrix4::from_diagonal(&Vector4::new(a, 0.5, 0.2, 0.1));
        let bm = Vector4::new(b, 0.0, 0.0, 0.0);
        let qm = Matrix4::from_diagonal(&Vector4::new(q, 1.0, 1.0, 1.0));
        let p = dare(&am, &bm, &qm, r).unwrap();
        assert!(
            (p[(0, 0)] - p_exact).abs() < 1e-10 * p_exact,
            "{} vs {p_exact}",
            p[(0, 0)]
        );
        // The decoupled stable states: p = q / (1 − a²).
        assert!((p[(1, 1)] - 1.0 / (1.0 - 0.25)).abs() < 1e-12);
    }

    #[test]
    fn riccati_residual_vanishes_and_loop_is_stable() {
        let model = ubot_like();
        let (a, b) = model.linearize().unwrap();
        let (ad, bd) = discretize(&a, &b, 0.001);
        let q = Matrix4::from_diagonal(&Vector4::new(100.0, 1.0, 1.0, 0.1));
        let p = dare(&ad, &bd, &q, 0.05).unwrap();
        let s = 0.05 + (bd.transpose() * p * bd)[0];
        let rhs =
            q + ad.transpose() * p * ad - ad.transpose() * p * bd * (bd.transpose() * p * ad) / s;
        assert!((rhs - p).norm() < 1e-8 * p.norm());
        let lqr = Lqr::design(&model, 0.001, [100.0, 1.0, 1.0, 0.1], 0.05).unwrap();
        assert!(lqr.spectral_radius < 1.0);
        // The open loop is unstable (an inverted pendulum).
        let open = ad
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        assert!(open > 1.0);
    }

    /// Against a forward-Euler simulation of the continuous A, B: the
    /// discretization agrees to first order in the sub-step.
    #[test]
    fn discretization_matches_fine_euler() {
        let (a, b) = ubot_like().linearize().unwrap();
        let (ad, bd) = discretize(&a, &b, 0.01);
        let mut s = Vector4::new(0.02, -0.1, 0.3, 0.5);
        let expect = ad * s + bd * 1.5;
        let n = 100_000;
        let h = 0.01 / n as f64;
        for _ in 0..n {
            s += (a * s + b * 1.5) * h;
        }
        assert!((s - expect).norm() < 1e-5 * expect.norm());
    }
}
