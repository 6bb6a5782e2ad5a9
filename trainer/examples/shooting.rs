//! Open-loop direct shooting for the time-optimal flight (experiment).
use glider_core::{origin_start, wrap_angle, Episode, Objective, Outcome, Params, TaskConfig};

fn fly(u: &[f64], sub: u32) -> (f64, f64, f64, f64, bool) {
    let p = Params::new(0.1, 200.0).unwrap();
    let task = TaskConfig::new(Objective::Time).with_substeps(sub);
    let mut ep = Episode::new(p, task, origin_start()).unwrap();
    for &a in u.iter().chain(std::iter::repeat(&0.0)).take(2000) {
        let s = ep.step_torque(a.clamp(-1.0, 1.0)).unwrap();
        if let Some(o) = s.outcome {
            let st = ep.state();
            return (
                st.x,
                wrap_angle(st.theta),
                ep.time(),
                ep.energy(),
                o == Outcome::Landed,
            );
        }
    }
    (f64::NAN, 0.0, 1e9, 0.0, false)
}

fn cost(u: &[f64], sub: u32, w: f64) -> f64 {
    let (x, th, t, _, landed) = fly(u, sub);
    if !landed {
        return 1e6;
    }
    let dth = th - std::f64::consts::FRAC_PI_4;
    t + w * ((x - 100.0).powi(2) + 10.0 * dth * dth)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let csv = std::fs::read_to_string(&args[1]).unwrap();
    let iters: usize = args.get(2).map_or(60, |s| s.parse().unwrap());
    let sub: u32 = 20;
    let mut u: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(7).unwrap().parse().unwrap())
        .collect();
    u.pop();
    let n = u.len() + 20;
    u.resize(n, 0.0);
    let mut w = 10.0;
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    let lr: f64 = std::env::var("LR").map_or(0.002, |s| s.parse().unwrap());
    for it in 0..iters {
        let c0 = cost(&u, sub, w);
        let (_, _, t, _, _) = fly(&u, sub);
        let active = ((t / 0.5).ceil() as usize + 1).min(n);
        let h = 1e-5;
        let mut g = vec![0.0; n];
        for k in 0..active {
            let mut up = u.clone();
            up[k] += h;
            let mut dn = u.clone();
            dn[k] -= h;
            g[k] = (cost(&up, sub, w) - cost(&dn, sub, w)) / (2.0 * h);
        }
        for k in 0..n {
            m[k] = 0.9 * m[k] + 0.1 * g[k];
            v[k] = 0.999 * v[k] + 0.001 * g[k] * g[k];
            let mh = m[k] / (1.0 - 0.9f64.powi(it as i32 + 1));
            let vh = v[k] / (1.0 - 0.999f64.powi(it as i32 + 1));
            u[k] = (u[k] - lr * mh / (vh.sqrt() + 1e-8)).clamp(-1.0, 1.0);
        }
        if it % 10 == 0 || it + 1 == iters {
            let (x, th, t, e, l) = fly(&u, sub);
            eprintln!(
                "it {it} cost {c0:.3} x {x:.3} th {:.2} T {t:.2} E {e:.2} landed {l}",
                th.to_degrees()
            );
            if (x - 100.0).abs() < 0.2 {
                w = (w * 1.5).min(1e4);
            }
        }
    }
    let (x, th, t, e, _) = fly(&u, 100);
    println!(
        "substeps 100: x {x:.4} th {:.3} T {t:.3} E {e:.3}",
        th.to_degrees()
    );
    let sat = u
        .iter()
        .take((t / 0.5) as usize)
        .filter(|a| a.abs() > 0.99)
        .count();
    println!("saturated {sat} of {}", (t / 0.5) as usize);
    let s: Vec<String> = u
        .iter()
        .take((t / 0.5) as usize + 1)
        .map(|a| format!("{a:.2}"))
        .collect();
    println!("{}", s.join(" "));
}
