//! One control interval (Δt = 0.5 at the default substeps) in f32 and f64,
//! and a whole passive flight from θ0 = 0.1.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use glider_core::{
    advance, height_above_ground, Episode, Objective, Params, Real, State, TaskConfig,
    DEFAULT_SUBSTEPS,
};

fn interval<R: Real>(c: &mut Criterion, name: &str) {
    let p = Params::<R>::new(R::from_f64(0.1), R::from_f64(200.0)).unwrap();
    let s = State {
        x: R::from_f64(10.0),
        y: R::from_f64(-5.0),
        theta: R::from_f64(0.3),
        u: R::from_f64(1.2),
        v: R::from_f64(-0.4),
        w: R::from_f64(0.2),
    };
    c.bench_function(name, |b| {
        b.iter(|| {
            advance(
                &p,
                black_box(&s),
                black_box(R::from_f64(0.3)),
                R::from_f64(0.5),
                DEFAULT_SUBSTEPS,
                height_above_ground,
            )
        })
    });
}

fn flight<R: Real>(c: &mut Criterion, name: &str) {
    let p = Params::<R>::new(R::from_f64(0.1), R::from_f64(200.0)).unwrap();
    let start = State::at_rest(R::ZERO, R::ZERO, R::from_f64(0.1));
    c.bench_function(name, |b| {
        b.iter(|| {
            let mut ep =
                Episode::new(p, TaskConfig::new(Objective::Time), black_box(start)).unwrap();
            while ep.outcome().is_none() {
                ep.step_torque(R::ZERO).unwrap();
            }
            ep.time()
        })
    });
}

fn benches(c: &mut Criterion) {
    interval::<f32>(c, "interval_f32");
    interval::<f64>(c, "interval_f64");
    flight::<f32>(c, "passive_flight_f32");
    flight::<f64>(c, "passive_flight_f64");
}

criterion_group!(g, benches);
criterion_main!(g);
