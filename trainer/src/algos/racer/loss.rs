//! The pieces of Racer's update (paper section 3.1), as pure functions of
//! one sampled step: the positive map of the advantage curvature, the σ
//! parametrisation, the ReF-ER far-policy rule and β update, the
//! per-sample loss and its gradient ([`sample_loss`], checked against
//! finite differences of [`surrogate`] in the tests), and Retrace.

/// The positive map of the advantage curvature, P = pos(l) =
/// ½(l + √(l² + 1)) (smooth, > 0, ≈ l for large l; the reference code's
/// map for positive outputs).
#[inline]
pub fn pos(l: f64) -> f64 {
    0.5 * (l + (l * l + 1.0).sqrt())
}

/// d pos / d l.
#[inline]
pub fn dpos(l: f64) -> f64 {
    0.5 * (1.0 + l / (l * l + 1.0).sqrt())
}

/// softplus(p) = ln(1 + eᵖ), computed without overflow.
#[inline]
pub fn softplus(p: f64) -> f64 {
    if p > 30.0 {
        p
    } else {
        p.exp().ln_1p()
    }
}

/// The policy std for the σ parameter p: σ = √softplus(p).
#[inline]
pub fn sigma_of(p: f64) -> f64 {
    softplus(p).sqrt()
}

/// dσ/dp for σ = √softplus(p).
#[inline]
pub fn dsigma_dp(p: f64) -> f64 {
    let sig = 1.0 / (1.0 + (-p).exp());
    sig / (2.0 * sigma_of(p))
}

/// The σ parameter for a given std: softplus⁻¹(σ²).
pub fn sigma_param_for(std: f64) -> f64 {
    (std * std).exp_m1().ln()
}

/// Log-density of N(m, σ²) at a.
#[inline]
pub fn log_normal(a: f64, m: f64, s: f64) -> f64 {
    let z = (a - m) / s;
    -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
}

/// Whether a step with importance weight ρ is far-policy for c_max.
#[inline]
pub fn is_far(rho: f64, c_max: f64) -> bool {
    !(rho <= c_max && rho >= 1.0 / c_max)
}

/// The ReF-ER β update for the far-policy fraction of the memory.
#[inline]
pub fn update_beta(beta: f64, far_fraction: f64, d: f64, eta: f64) -> f64 {
    if far_fraction > d {
        (1.0 - eta) * beta
    } else {
        (1.0 - eta) * beta + eta
    }
}

/// One sampled step as the update sees it: the network's outputs and σ
/// parameter now, and what the memory holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleIn {
    /// V(s).
    pub v: f64,
    /// l(s) (raw output; P = pos(l)).
    pub l: f64,
    /// m(s).
    pub m: f64,
    /// σ parameter (σ = √softplus(p)).
    pub sigma_p: f64,
    /// The action taken.
    pub a: f64,
    /// Behaviour policy mean.
    pub mu_m: f64,
    /// Behaviour policy std.
    pub mu_s: f64,
    /// Retrace target (scaled reward units).
    pub q_ret: f64,
    /// ReF-ER β.
    pub beta: f64,
    /// ReF-ER c_max.
    pub c_max: f64,
}

/// The update's result for one sampled step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleOut {
    /// ρ = π(a|s)/μ(a|s) under the current policy.
    pub rho: f64,
    /// V(s) now.
    pub v: f64,
    /// Q(s, a) now.
    pub q: f64,
    /// Far-policy for c_max.
    pub far: bool,
    /// Value of the surrogate loss (for diagnostics and gradient checks).
    pub loss: f64,
    /// d loss / d V.
    pub d_v: f64,
    /// d loss / d l.
    pub d_l: f64,
    /// d loss / d m.
    pub d_m: f64,
    /// d loss / d σ parameter.
    pub d_sigma_p: f64,
}

/// KL(μ‖π) for 1-D Gaussians μ = N(mu_m, mu_s²), π = N(m, s²).
#[inline]
pub fn kl_mu_pi(mu_m: f64, mu_s: f64, m: f64, s: f64) -> f64 {
    (s / mu_s).ln() + (mu_s * mu_s + (mu_m - m) * (mu_m - m)) / (2.0 * s * s) - 0.5
}

/// The surrogate loss of one sampled step, with the quantities that the
/// update holds constant (ρ, Q_ret − V in the policy gradient; m and σ inside
/// Q) taken from `frozen`, and everything else from `live`. Its gradient with
/// respect to `live` at `live == frozen` is what [`sample_loss`] returns; the
/// gradient checks use it.
pub fn surrogate(live: &SampleIn, frozen: &SampleIn) -> f64 {
    let f = frozen;
    let fs = sigma_of(f.sigma_p);
    let rho = (log_normal(f.a, f.m, fs) - log_normal(f.a, f.mu_m, f.mu_s)).exp();
    let s = sigma_of(live.sigma_p);
    let kl = (1.0 - f.beta) * kl_mu_pi(f.mu_m, f.mu_s, live.m, s);
    if is_far(rho, f.c_max) {
        return kl;
    }
    let q = live.v - 0.5 * pos(live.l) * ((f.a - f.m).powi(2) - fs * fs);
    let value = f.beta * rho.min(1.0) * 0.5 * (f.q_ret - q).powi(2);
    let adv = f.q_ret - f.v;
    let pg = -f.beta * rho * adv * log_normal(f.a, live.m, s);
    value + pg + kl
}

/// ρ, Q and the gradient of the Racer/ReF-ER loss of one sampled step
/// (module docs, point 5), in f64.
pub fn sample_loss(x: &SampleIn) -> SampleOut {
    let s = sigma_of(x.sigma_p);
    let rho = (log_normal(x.a, x.m, s) - log_normal(x.a, x.mu_m, x.mu_s)).exp();
    let d = x.a - x.m;
    let p = pos(x.l);
    let q = x.v - 0.5 * p * (d * d - s * s);
    let far = is_far(rho, x.c_max);
    // KL(μ‖π) gradient with respect to π's mean and std.
    let w_kl = 1.0 - x.beta;
    let dkl_dm = (x.m - x.mu_m) / (s * s);
    let dkl_ds = 1.0 / s - (x.mu_s * x.mu_s + (x.mu_m - x.m).powi(2)) / (s * s * s);
    let mut out = SampleOut {
        rho,
        v: x.v,
        q,
        far,
        loss: w_kl * kl_mu_pi(x.mu_m, x.mu_s, x.m, s),
        d_v: 0.0,
        d_l: 0.0,
        d_m: w_kl * dkl_dm,
        d_sigma_p: 0.0,
    };
    let mut d_s = w_kl * dkl_ds;
    if !far {
        let err = x.q_ret - q;
        let wq = x.beta * rho.min(1.0);
        out.loss += wq * 0.5 * err * err;
        out.d_v = -wq * err;
        out.d_l = wq * err * 0.5 * (d * d - s * s) * dpos(x.l);
        let c = x.beta * rho * (x.q_ret - x.v);
        out.loss -= c * log_normal(x.a, x.m, s);
        out.d_m -= c * d / (s * s);
        d_s -= c * (d * d / (s * s * s) - 1.0 / s);
    }
    out.d_sigma_p = d_s * dsigma_dp(x.sigma_p);
    out
}

/// Retrace targets of one episode, backwards from step `from` (inclusive)
/// to 0: `q_ret[t] = scale·r[t] + γ·(v[t+1] + λ·min(1, ρ[t+1])·(q_ret[t+1] − q[t+1]))`,
/// with `q_ret[n−1] = scale·r[n−1] + γ·v_end` (`v_end` = 0 after a terminal
/// state, V(s_T) after a truncation).
///
/// Computed in f32 as `q_ret[t] = a_t + b_t·q_ret[t+1]` with
/// `a_t = scale·r[t] + γ·(v[t+1] − c·q[t+1])`, `b_t = γ·c`, `c = λ·min(1, ρ[t+1])`:
/// the only serial dependency is one multiply and one add per step (this
/// loop runs for every sampled step, it was 40% of a gradient step when it
/// carried the f64 form). A refresh from `from` gives the same bits as one
/// from the end when the later entries did not change.
#[allow(clippy::too_many_arguments)]
pub fn retrace(
    rewards: &[f32],
    v: &[f32],
    q: &[f32],
    rho: &[f32],
    v_end: f64,
    scale: f64,
    gamma: f64,
    lambda: f64,
    q_ret: &mut [f32],
    from: usize,
) {
    let n = rewards.len();
    if n == 0 {
        return;
    }
    let from = from.min(n - 1);
    let (scale, gamma, lambda) = (scale as f32, gamma as f32, lambda as f32);
    let mut next = if from + 1 == n {
        q_ret[from] = scale * rewards[from] + gamma * v_end as f32;
        if from == 0 {
            return;
        }
        q_ret[from]
    } else {
        q_ret[from + 1]
    };
    let top = if from + 1 == n { from - 1 } else { from };
    for t in (0..=top).rev() {
        let c = lambda * rho[t + 1].min(1.0);
        let a = scale * rewards[t] + gamma * (v[t + 1] - c * q[t + 1]);
        next = a + (gamma * c) * next;
        q_ret[t] = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> SampleIn {
        SampleIn {
            v: 0.3,
            l: 0.7,
            m: 0.2,
            sigma_p: sigma_param_for(0.45),
            a: 0.5,
            mu_m: 0.25,
            mu_s: 0.5,
            q_ret: 1.4,
            beta: 0.8,
            c_max: 2.0,
        }
    }

    fn check_grad(x: SampleIn) {
        let g = sample_loss(&x);
        assert!((g.loss - surrogate(&x, &x)).abs() < 1e-12);
        let h = 1e-6;
        let fd = |f: &dyn Fn(&mut SampleIn, f64)| {
            let mut p = x;
            f(&mut p, h);
            let mut m = x;
            f(&mut m, -h);
            (surrogate(&p, &x) - surrogate(&m, &x)) / (2.0 * h)
        };
        let cases: [(f64, f64); 4] = [
            (g.d_v, fd(&|s, h| s.v += h)),
            (g.d_l, fd(&|s, h| s.l += h)),
            (g.d_m, fd(&|s, h| s.m += h)),
            (g.d_sigma_p, fd(&|s, h| s.sigma_p += h)),
        ];
        for (k, (an, num)) in cases.iter().enumerate() {
            assert!(
                (an - num).abs() < 1e-6 * (1.0 + num.abs()),
                "output {k}: {an} vs {num}"
            );
        }
    }

    #[test]
    fn racer_loss_gradient_near_policy() {
        let x = base();
        assert!(!sample_loss(&x).far);
        check_grad(x);
        check_grad(SampleIn {
            q_ret: -3.0,
            a: -0.1,
            l: -1.2,
            ..x
        });
    }

    #[test]
    fn racer_loss_gradient_far_policy() {
        let x = SampleIn {
            a: 1.9,
            mu_m: 1.5,
            m: -0.5,
            ..base()
        };
        let g = sample_loss(&x);
        assert!(g.far, "rho {}", g.rho);
        assert_eq!((g.d_v, g.d_l), (0.0, 0.0));
        check_grad(x);
    }

    #[test]
    fn q_expectation_is_v() {
        // E_π[Q] = V: average Q over a fine quadrature of N(m, σ²).
        let x = base();
        let s = sigma_of(x.sigma_p);
        let (mut num, mut den) = (0.0, 0.0);
        for i in -4000..=4000 {
            let a = x.m + s * i as f64 * 0.002;
            let w = log_normal(a, x.m, s).exp();
            num += w * sample_loss(&SampleIn { a, ..x }).q;
            den += w;
        }
        assert!((num / den - x.v).abs() < 1e-6);
    }

    #[test]
    fn retrace_by_hand() {
        // Three steps, terminal. scale 2, γ = 1.
        let r = [1.0f32, -0.5, 3.0];
        let v = [0.2f32, 0.4, 0.6];
        let q = [0.1f32, 0.3, 0.9];
        let rho = [1.0f32, 0.5, 2.0];
        let mut qr = [0.0f32; 3];
        retrace(&r, &v, &q, &rho, 0.0, 2.0, 1.0, 1.0, &mut qr, 2);
        // q_ret[2] = 2·3 = 6
        // q_ret[1] = 2·(−0.5) + 0.6 + min(1, 2)·(6 − 0.9) = −1 + 0.6 + 5.1 = 4.7
        // q_ret[0] = 2·1 + 0.4 + 0.5·(4.7 − 0.3) = 2 + 0.4 + 2.2 = 4.6
        let want = [4.6f32, 4.7, 6.0];
        for (a, b) in qr.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{qr:?}");
        }
        // Truncated: bootstrap from V(s_T) = 1.5, γ = 0.5.
        retrace(&r, &v, &q, &rho, 1.5, 1.0, 0.5, 1.0, &mut qr, 2);
        assert!((qr[2] - (3.0 + 0.75)).abs() < 1e-6);
        // λ = 0.5 halves every trace coefficient.
        retrace(&r, &v, &q, &rho, 0.0, 2.0, 1.0, 0.5, &mut qr, 2);
        // q_ret[1] = −1 + 0.6 + 0.5·1·(6 − 0.9) = 2.15
        // q_ret[0] = 2 + 0.4 + 0.5·0.5·(2.15 − 0.3) = 2.8625
        let want = [2.8625f32, 2.15, 6.0];
        for (a, b) in qr.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{qr:?}");
        }
        // λ = 0: one-step targets r + γ·V(s').
        retrace(&r, &v, &q, &rho, 0.0, 2.0, 1.0, 0.0, &mut qr, 2);
        assert!(
            (qr[0] - 2.4).abs() < 1e-6 && (qr[1] + 0.4).abs() < 1e-6,
            "{qr:?}"
        );
    }

    #[test]
    fn retrace_partial_refresh_equals_full_and_f64_form() {
        let n = 300;
        let f = |k: usize, a: f64| ((k as f64 * a).sin() * 1.7) as f32;
        let r: Vec<f32> = (0..n).map(|k| f(k, 0.37)).collect();
        let v: Vec<f32> = (0..n).map(|k| f(k, 0.11)).collect();
        let q: Vec<f32> = (0..n).map(|k| f(k, 0.23)).collect();
        let rho: Vec<f32> = (0..n).map(|k| 0.3 + f(k, 0.05).abs()).collect();
        let mut full = vec![0.0f32; n];
        retrace(&r, &v, &q, &rho, 0.4, 0.8, 1.0, 1.0, &mut full, n);
        for from in [0, 1, 150, n - 2, n - 1] {
            let mut part = full.clone();
            part[..=from].iter_mut().for_each(|x| *x = f32::NAN);
            retrace(&r, &v, &q, &rho, 0.4, 0.8, 1.0, 1.0, &mut part, from);
            assert_eq!(
                part.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                full.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "from {from}"
            );
        }
        // The f64 recursion as the docs state it.
        let mut want = vec![0.0f64; n];
        want[n - 1] = 0.8 * r[n - 1] as f64 + 0.4;
        for t in (0..n - 1).rev() {
            let c = (rho[t + 1] as f64).min(1.0);
            want[t] = 0.8 * r[t] as f64 + v[t + 1] as f64 + c * (want[t + 1] - q[t + 1] as f64);
        }
        for t in 0..n {
            assert!(
                (full[t] as f64 - want[t]).abs() < 1e-4 * (1.0 + want[t].abs()),
                "t {t}"
            );
        }
    }

    #[test]
    fn far_policy_rule_and_beta_update() {
        assert!(!is_far(1.0, 2.0));
        assert!(!is_far(2.0, 2.0) && !is_far(0.5, 2.0));
        assert!(is_far(2.01, 2.0) && is_far(0.49, 2.0));
        assert!(is_far(f64::NAN, 2.0));
        // Above D: shrink; at or below: move towards 1.
        assert!((update_beta(0.5, 0.06, 0.05, 0.1) - 0.45).abs() < 1e-12);
        assert!((update_beta(0.5, 0.05, 0.05, 0.1) - 0.55).abs() < 1e-12);
        assert!((update_beta(1.0, 0.0, 0.05, 0.1) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sigma_parametrisation() {
        let p = sigma_param_for(0.2f64.sqrt());
        assert!((sigma_of(p) - 0.2f64.sqrt()).abs() < 1e-12);
        let h = 1e-6;
        let fd = (sigma_of(p + h) - sigma_of(p - h)) / (2.0 * h);
        assert!((fd - dsigma_dp(p)).abs() < 1e-8);
    }
}
