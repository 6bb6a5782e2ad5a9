//! The ODE model of paper section 2: equations 2.1–2.6 with the closure 2.7–2.9.

use crate::Real;
use core::fmt;

/// The six numbers of the fluid-force closure Ψ = {A, B, μ, ν, C_T, C_R}.
///
/// The robustness study of the paper multiplies each of them by log-normal
/// noise at the start of a trajectory, so they are plain data that can be
/// set per trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closure<R> {
    /// Drag coefficient A (paper: 1.4).
    pub a: R,
    /// Drag anisotropy B (paper: 1).
    pub b: R,
    /// Linear rotational damping μ (paper: 0.2).
    pub mu: R,
    /// Quadratic rotational damping ν (paper: 0.2).
    pub nu: R,
    /// Translational circulation coefficient C_T (paper: 1.2).
    pub c_t: R,
    /// Rotational circulation coefficient C_R (paper: π).
    pub c_r: R,
}

impl<R: Real> Closure<R> {
    /// The paper's values: A=1.4, B=1, μ=ν=0.2, C_T=1.2, C_R=π.
    pub fn paper() -> Self {
        Self {
            a: R::from_f64(1.4),
            b: R::ONE,
            mu: R::from_f64(0.2),
            nu: R::from_f64(0.2),
            c_t: R::from_f64(1.2),
            c_r: R::PI,
        }
    }

    /// Each coefficient multiplied by its own factor (robustness study:
    /// `factors[i]` is a log-normal sample ξ_i), in the order A, B, μ, ν, C_T, C_R.
    pub fn scaled(&self, factors: [R; 6]) -> Self {
        Self {
            a: self.a * factors[0],
            b: self.b * factors[1],
            mu: self.mu * factors[2],
            nu: self.nu * factors[3],
            c_t: self.c_t * factors[4],
            c_r: self.c_r * factors[5],
        }
    }
}

impl<R: Real> Default for Closure<R> {
    fn default() -> Self {
        Self::paper()
    }
}

/// Which physical parameter a [`ParamError`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Param {
    /// Aspect ratio β = b/a.
    Beta,
    /// Density ratio ρ* = ρ_s/ρ_f.
    Rho,
    /// Closure coefficient A.
    A,
    /// Closure coefficient B.
    B,
    /// Closure coefficient μ.
    Mu,
    /// Closure coefficient ν.
    Nu,
    /// Closure coefficient C_T.
    CT,
    /// Closure coefficient C_R.
    CR,
    /// Integrator substeps per control interval.
    Substeps,
    /// Control interval Δt.
    Dt,
}

impl Param {
    /// The symbol used in the paper and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Param::Beta => "beta",
            Param::Rho => "rho*",
            Param::A => "A",
            Param::B => "B",
            Param::Mu => "mu",
            Param::Nu => "nu",
            Param::CT => "C_T",
            Param::CR => "C_R",
            Param::Substeps => "substeps",
            Param::Dt => "dt",
        }
    }
}

/// Why a parameter was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ParamProblem {
    /// NaN or infinite.
    NotFinite,
    /// Zero or negative where a positive value is required.
    NotPositive,
    /// Outside the allowed range (β must lie in (0, 1]; substeps in 1..=100000).
    OutOfRange,
}

/// A parameter that cannot describe a physical glider.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamError {
    /// Which parameter.
    pub param: Param,
    /// What is wrong with it.
    pub problem: ParamProblem,
    /// The offending value (as f64).
    pub value: f64,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let why = match (self.problem, self.param) {
            (ParamProblem::NotFinite, _) => "must be finite",
            (ParamProblem::NotPositive, _) => "must be positive",
            (ParamProblem::OutOfRange, Param::Beta) => "must lie in (0, 1]",
            (ParamProblem::OutOfRange, Param::Substeps) => "must lie in 1..=100000",
            (ParamProblem::OutOfRange, _) => "is out of range",
        };
        write!(f, "invalid {} = {}: {}", self.param.name(), self.value, why)
    }
}

fn check_positive<R: Real>(param: Param, v: R) -> Result<(), ParamError> {
    let value = v.to_f64();
    if !v.is_finite() {
        return Err(ParamError {
            param,
            problem: ParamProblem::NotFinite,
            value,
        });
    }
    if v <= R::ZERO {
        return Err(ParamError {
            param,
            problem: ParamProblem::NotPositive,
            value,
        });
    }
    Ok(())
}

/// The physical parameters of one glider, validated, with the constant
/// coefficients of equations 2.1–2.3 precomputed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params<R> {
    beta: R,
    rho: R,
    closure: Closure<R>,
    // Derived coefficients.
    inertia: R,
    inv_mass_u: R,
    inv_mass_v: R,
    inv_inertia_w: R,
    mass_u: R,
    mass_v: R,
    one_minus_beta2: R,
}

impl<R: Real> Params<R> {
    /// A glider with aspect ratio `beta` and density ratio `rho` and the
    /// paper's closure.
    ///
    /// # Errors
    /// [`ParamError`] if β is not in (0, 1] or ρ* is not finite and positive.
    pub fn new(beta: R, rho: R) -> Result<Self, ParamError> {
        Self::with_closure(beta, rho, Closure::paper())
    }

    /// A glider with an explicit closure Ψ.
    ///
    /// # Errors
    /// [`ParamError`] naming the first value that is not finite and positive
    /// (and β not above 1).
    pub fn with_closure(beta: R, rho: R, closure: Closure<R>) -> Result<Self, ParamError> {
        check_positive(Param::Beta, beta)?;
        if beta > R::ONE {
            return Err(ParamError {
                param: Param::Beta,
                problem: ParamProblem::OutOfRange,
                value: beta.to_f64(),
            });
        }
        check_positive(Param::Rho, rho)?;
        check_positive(Param::A, closure.a)?;
        check_positive(Param::B, closure.b)?;
        check_positive(Param::Mu, closure.mu)?;
        check_positive(Param::Nu, closure.nu)?;
        check_positive(Param::CT, closure.c_t)?;
        check_positive(Param::CR, closure.c_r)?;
        let inertia = beta * rho;
        let beta2 = beta * beta;
        let one = R::ONE;
        let mass_u = inertia + beta2;
        let mass_v = inertia + one;
        let one_minus_beta2 = one - beta2;
        let half = R::from_f64(0.5);
        let quarter = R::from_f64(0.25);
        let rot = quarter * (inertia * (one + beta2) + half * one_minus_beta2 * one_minus_beta2);
        Ok(Self {
            beta,
            rho,
            closure,
            inertia,
            inv_mass_u: one / mass_u,
            inv_mass_v: one / mass_v,
            inv_inertia_w: one / rot,
            mass_u,
            mass_v,
            one_minus_beta2,
        })
    }

    /// Aspect ratio β.
    pub fn beta(&self) -> R {
        self.beta
    }
    /// Density ratio ρ*.
    pub fn rho(&self) -> R {
        self.rho
    }
    /// Dimensionless moment of inertia I = β·ρ*.
    pub fn inertia(&self) -> R {
        self.inertia
    }
    /// The closure Ψ in use.
    pub fn closure(&self) -> &Closure<R> {
        &self.closure
    }

    /// Time derivative of `s` under the constant torque `tau`
    /// (equations 2.1–2.6 with 2.7–2.9).
    ///
    /// At rest (u = v = 0) the terms F·u, F·v and uv/√(u²+v²) are continuous
    /// and tend to 0; they are evaluated as exactly 0 there, so no NaN can
    /// arise from a finite state.
    #[inline]
    pub fn rhs(&self, s: &State<R>, tau: R) -> State<R> {
        let c = &self.closure;
        let (u, v, w) = (s.u, s.v, s.w);
        let (sin_t, cos_t) = s.theta.sin_cos();
        let inv_pi = R::ONE / R::PI;
        let speed2 = u * u + v * v;
        // F·u, F·v and uv/|V|, written so that they are finite and continuous at rest.
        let (fu, fv, uv_over_speed) = if speed2 > R::ZERO {
            let speed = speed2.sqrt();
            // F = (1/π)(A·|V| − B(u² − v²)/|V|)
            let f = inv_pi * (c.a * speed - c.b * ((u * u - v * v) / speed));
            (f * u, f * v, (u * v) / speed)
        } else {
            (R::ZERO, R::ZERO, R::ZERO)
        };
        let two_over_pi = R::from_f64(2.0) * inv_pi;
        let gamma = two_over_pi * (c.c_r * w - c.c_t * uv_over_speed);
        let m = R::from_f64(0.2) * (c.mu + c.nu * w.abs()) * w;
        let du = (self.mass_v * v * w - gamma * v - sin_t - fu) * self.inv_mass_u;
        let dv = (-(self.mass_u * u * w) + gamma * u - cos_t - fv) * self.inv_mass_v;
        let dw = (-(self.one_minus_beta2 * u * v) - m + tau) * self.inv_inertia_w;
        State {
            x: u * cos_t - v * sin_t,
            y: u * sin_t + v * cos_t,
            theta: w,
            u: du,
            v: dv,
            w: dw,
        }
    }
}

/// The state (x, y, θ, u, v, w): position of the centre of mass in the
/// fixed frame, the angle of the major axis to the x axis, the velocity in
/// the body frame and the angular velocity. Gravity points along −y.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State<R> {
    /// Horizontal position.
    pub x: R,
    /// Height (gravity along −y).
    pub y: R,
    /// Angle of the major axis to the x axis, not wrapped.
    pub theta: R,
    /// Velocity along the major axis (body frame).
    pub u: R,
    /// Velocity along the minor axis (body frame).
    pub v: R,
    /// Angular velocity.
    pub w: R,
}

impl<R: Real> State<R> {
    /// At rest at (x, y) with angle θ.
    pub fn at_rest(x: R, y: R, theta: R) -> Self {
        Self {
            x,
            y,
            theta,
            ..Self::default()
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite()
            && self.y.is_finite()
            && self.theta.is_finite()
            && self.u.is_finite()
            && self.v.is_finite()
            && self.w.is_finite()
    }

    /// `self + h·d`, component by component (plain multiply then add).
    #[inline]
    pub fn add_scaled(&self, d: &State<R>, h: R) -> State<R> {
        State {
            x: self.x + h * d.x,
            y: self.y + h * d.y,
            theta: self.theta + h * d.theta,
            u: self.u + h * d.u,
            v: self.v + h * d.v,
            w: self.w + h * d.w,
        }
    }

    /// The components in the order (x, y, θ, u, v, w).
    pub fn to_array(&self) -> [R; 6] {
        [self.x, self.y, self.theta, self.u, self.v, self.w]
    }

    /// Converts each component to another precision.
    pub fn cast<S: Real>(&self) -> State<S> {
        State {
            x: S::from_f64(self.x.to_f64()),
            y: S::from_f64(self.y.to_f64()),
            theta: S::from_f64(self.theta.to_f64()),
            u: S::from_f64(self.u.to_f64()),
            v: S::from_f64(self.v.to_f64()),
            w: S::from_f64(self.w.to_f64()),
        }
    }
}

impl core::error::Error for ParamError {}
