//! Initial guesses for the shooting nodes: a reference flight (a policy's,
//! a constant torque's, or an earlier solution) sampled on a new grid.

use glider_core::{origin_start, Episode, Objective, Outcome, Params, State, TaskConfig};

/// A flight on some time grid: the state at each `t[k]`, the torque held
/// from `t[k]` to `t[k+1]` (the last row is the landing, its torque unused).
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// Times, increasing, from 0.
    pub t: Vec<f64>,
    /// States at those times.
    pub states: Vec<State<f64>>,
    /// Torques held from each time on.
    pub tau: Vec<f64>,
}

impl Reference {
    /// From rows `t,x,y,theta,u,v,w,tau` (as `glider eval --out` writes them).
    pub fn from_rows(rows: &[Vec<f64>]) -> Option<Self> {
        if rows.len() < 2 || rows.iter().any(|r| r.len() < 8) {
            return None;
        }
        Some(Self {
            t: rows.iter().map(|r| r[0]).collect(),
            states: rows
                .iter()
                .map(|r| State {
                    x: r[1],
                    y: r[2],
                    theta: r[3],
                    u: r[4],
                    v: r[5],
                    w: r[6],
                })
                .collect(),
            tau: rows.iter().map(|r| r[7]).collect(),
        })
    }

    /// From the text of an earlier solution's `trajectory.csv` (header
    /// `t,x,y,theta,u,v,w,tau,node`): its shooting nodes (rows with node = 1;
    /// every row when there is no `node` column).
    pub fn from_trajectory_csv(text: &str) -> Option<Self> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next()?.trim().split(',').collect();
        if header.get(..8)? != ["t", "x", "y", "theta", "u", "v", "w", "tau"] {
            return None;
        }
        let node = header.iter().position(|h| *h == "node");
        let mut rows = Vec::new();
        for l in lines.filter(|l| !l.trim().is_empty()) {
            let r: Vec<f64> = l
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .ok()?;
            if r.len() < header.len() {
                return None;
            }
            if node.map_or(true, |i| r[i] == 1.0) {
                rows.push(r);
            }
        }
        Self::from_rows(&rows)
    }

    /// Landing time of the reference.
    pub fn duration(&self) -> f64 {
        *self.t.last().unwrap_or(&0.0)
    }

    /// The final angle.
    pub fn final_theta(&self) -> f64 {
        self.states.last().map_or(0.0, |s| s.theta)
    }

    /// The number of whole turns N nearest to the landing angle, θ_T ≈ π/4 + 2πN.
    pub fn turns(&self) -> i32 {
        let q = core::f64::consts::PI;
        ((self.final_theta() - q / 4.0) / (2.0 * q)).round() as i32
    }

    fn segment(&self, t: f64) -> usize {
        match self.t.iter().position(|&tk| tk > t) {
            Some(0) => 0,
            Some(i) => i - 1,
            None => self.t.len() - 2,
        }
    }

    /// The state at `t` (linear interpolation, clamped to the ends).
    pub fn state_at(&self, t: f64) -> State<f64> {
        let i = self.segment(t).min(self.t.len() - 2);
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let w = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (self.states[i].to_array(), self.states[i + 1].to_array());
        let c: Vec<f64> = a.iter().zip(b).map(|(p, q)| p + w * (q - p)).collect();
        State {
            x: c[0],
            y: c[1],
            theta: c[2],
            u: c[3],
            v: c[4],
            w: c[5],
        }
    }

    /// The torque held at `t`.
    pub fn tau_at(&self, t: f64) -> f64 {
        self.tau[self.segment(t)]
    }

    /// The same flight with θ and w scaled so that it lands at `theta_goal`.
    pub fn with_final_theta(&self, theta_goal: f64) -> Self {
        let th = self.final_theta();
        let f = if th.abs() > 1e-9 {
            theta_goal / th
        } else {
            1.0
        };
        let mut r = self.clone();
        for s in &mut r.states {
            s.theta *= f;
            s.w *= f;
        }
        r
    }
}

/// The open-loop flight from rest at the origin under a constant torque, at
/// most `t_limit` long, with its landing x (`None` if it did not land).
pub fn constant_torque_flight(
    params: &Params<f64>,
    tau: f64,
    dt: f64,
    substeps: u32,
    t_limit: f64,
) -> Option<(Reference, f64)> {
    let mut task = TaskConfig::<f64>::new(Objective::Time).with_substeps(substeps);
    task.dt = dt;
    task.x_min = -1e9;
    task.x_max = 1e9;
    task.t_max = t_limit;
    let mut ep = Episode::new(*params, task, origin_start()).ok()?;
    let mut r = Reference {
        t: vec![0.0],
        states: vec![origin_start()],
        tau: vec![tau],
    };
    loop {
        let st = ep.step_torque(tau).ok()?;
        r.t.push(ep.time());
        r.states.push(*ep.state());
        r.tau.push(tau);
        match st.outcome {
            None => {}
            Some(Outcome::Landed) => return Some((r, ep.state().x)),
            Some(_) => return None,
        }
    }
}

/// Among constant torques −1, −0.95, …, 1, the flight that lands nearest to
/// `x_goal` (the default initial guess when no policy is given).
pub fn best_constant_torque(
    params: &Params<f64>,
    x_goal: f64,
    dt: f64,
    substeps: u32,
    t_limit: f64,
) -> Option<Reference> {
    (0..=40)
        .filter_map(|i| {
            let tau = -1.0 + 0.05 * i as f64;
            constant_torque_flight(params, tau, dt, substeps, t_limit)
        })
        .min_by(|a, b| (a.1 - x_goal).abs().total_cmp(&(b.1 - x_goal).abs()))
        .map(|(r, _)| r)
}
