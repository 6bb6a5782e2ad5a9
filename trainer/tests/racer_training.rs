//! Training-level tests of Racer: learning on a small problem, determinism,
//! resume-equals-uninterrupted, and the divergence guard.
use trainer::algos::racer::{Config, Racer};
use trainer::common::Algorithm;
use trainer::common::Shared;
use trainer::common::TrainError;

/// A small, fast configuration (debug builds run the tests).
fn tiny(seed: u64) -> Config {
    Config {
        shared: Shared {
            seed,
            hidden: vec![16, 16],
            warmup_steps: 1024,
            substeps: 10,
            threads: 1,
            ..Shared::default()
        },
        batch_size: 32,
        memory_size: Some(1 << 15),
        learning_rate: 1e-3,
        // The reference γ: with it this tiny network moves its landings
        // towards x_G within 300 episodes (with the time task's default
        // 0.99 it moves them by only ≈ 9 in that budget; the full-size
        // default is measured in the seed study).
        gamma: Some(1.0),
        // One thread: the split changes the bits, and this seed's
        // 300-episode budget was measured with one (with 2 it moves the
        // landings by only ≈ 12 in that budget).
        ..Config::default()
    }
}

#[test]
fn smoke_training_moves_landings_towards_the_target() {
    let mut r = Racer::new(tiny(7)).unwrap();
    let mut xs = Vec::new();
    while xs.len() < 300 {
        let s = r.run_episode().unwrap();
        xs.push(s.x_t);
    }
    let mean = |v: &[f64]| v.iter().map(|x| (x - 100.0).abs()).sum::<f64>() / v.len() as f64;
    let first = mean(&xs[..50]);
    let last = mean(&xs[xs.len() - 50..]);
    eprintln!("mean |x_T - 100|: first 50 episodes {first:.1}, last 50 {last:.1}");
    assert!(last < first - 20.0, "first {first}, last {last}");
}

fn run(cfg: Config, episodes: u64) -> Racer {
    let mut r = Racer::new(cfg).unwrap();
    while r.episodes < episodes {
        r.run_episode().unwrap();
    }
    r
}

#[test]
fn resume_equals_uninterrupted_and_threads_are_deterministic() {
    let cfg = Config {
        shared: Shared {
            threads: 2,
            ..tiny(3).shared
        },
        ..tiny(3)
    };
    let whole = run(cfg.clone(), 16);
    assert!(whole.grad_steps > 0, "the test must cover gradient steps");
    let again = run(cfg.clone(), 16);
    assert_eq!(
        whole.net.params, again.net.params,
        "same seed and threads, same bits"
    );

    let dir = std::env::temp_dir().join(format!("racer-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.bin");
    let half = run(cfg, 10);
    half.save(&path).unwrap();
    let mut resumed = Racer::load(&path).unwrap();
    while resumed.episodes < 16 {
        resumed.run_episode().unwrap();
    }
    std::fs::remove_dir_all(&dir).ok();
    let bits = |r: &Racer| r.net.params.iter().map(|p| p.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&whole), bits(&resumed));
    assert_eq!(whole.sigma_p.to_bits(), resumed.sigma_p.to_bits());
    assert_eq!(whole.beta_ref.to_bits(), resumed.beta_ref.to_bits());
    assert_eq!(whole.memory, resumed.memory);
}

#[test]
fn checkpoints_refuse_other_versions_and_corruption() {
    let dir = std::env::temp_dir().join(format!("racer-ckpt-version-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.bin");
    run(tiny(7), 2).save(&path).unwrap();
    let good = std::fs::read(&path).unwrap();
    assert_eq!(&good[..12], trainer::common::checkpoint::CHECKPOINT_MAGIC);
    let mut bumped = good.clone();
    bumped[12] = bumped[12].wrapping_add(1);
    let bumped_msg = format!(
        "(version {})",
        trainer::common::checkpoint::CHECKPOINT_VERSION + 1
    );
    let headless = good[14..].to_vec();
    let mut cut = good.clone();
    cut.truncate(good.len() / 2);
    for (name, bytes, want) in [
        ("bumped", bumped, bumped_msg.as_str()),
        ("headless", headless, "no checkpoint header"),
        ("cut", cut, "truncated or appended"),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = Racer::load(&p).expect_err(name).to_string();
        assert!(e.contains(want) && e.contains(name), "{name}: {e}");
    }
    assert!(Racer::load(&path).is_ok());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_non_finite_weight_stops_training() {
    let mut r = run(tiny(5), 1);
    while r.norm.is_none() {
        r.run_episode().unwrap();
    }
    r.net.params[3] = f32::NAN;
    match r.grad_step() {
        Err(TrainError::Diverged { .. }) => {}
        other => panic!("expected divergence, got {other:?}"),
    }
    assert!(trainer::common::evaluate::actor_spec(&r, "nan", None)
        .map(|s| trainer::common::evaluate::encode_spec(&s).is_err())
        .unwrap_or(true));
}

#[test]
fn exported_actor_is_the_trained_mean() {
    let mut r = run(tiny(11), 1);
    while r.norm.is_none() || r.grad_steps < 200 {
        r.run_episode().unwrap();
    }
    let spec = trainer::common::evaluate::actor_spec(&r, "t", None).unwrap();
    let bytes = trainer::common::evaluate::encode_spec(&spec).unwrap();
    let view = policy_runtime::PolicyView::from_bytes(bytes.as_bytes()).unwrap();
    let mut scratch = vec![0.0; view.arch().scratch_len()];
    let mut out = [0.0f32];
    let obs = r.memory.episodes[0].obs.clone();
    for o in obs.iter().take(50) {
        view.forward(o, &mut scratch, &mut out).unwrap();
        let m = r.outputs(o).unwrap()[trainer::algos::racer::OUT_M];
        assert!(
            (out[0] - m).abs() <= 1e-5 * (1.0 + m.abs()),
            "runtime {} vs training {m}",
            out[0]
        );
    }
    // The flight through the runtime is deterministic.
    let a = trainer::flight::eval::fly(
        bytes.as_bytes(),
        0.0,
        0.0,
        trainer::flight::eval::Precision::F64,
    )
    .unwrap();
    let b = trainer::flight::eval::fly(
        bytes.as_bytes(),
        0.0,
        0.0,
        trainer::flight::eval::Precision::F64,
    )
    .unwrap();
    assert_eq!(a, b);
}

#[test]
fn sigma_anneal_caps_sigma_on_its_schedule() {
    let cfg = Config {
        sigma_anneal_start: Some(3000),
        sigma_anneal_from: 0.4,
        sigma_anneal_halflife: 1000.0,
        sigma_final: 0.15,
        ..tiny(5)
    };
    let mut r = Racer::new(cfg.clone()).unwrap();
    assert_eq!(r.sigma_cap(), None, "no cap before the start");
    let mut seen_cap = false;
    while r.env_steps < 7000 {
        r.run_episode().unwrap();
        if let Some(cap) = r.sigma_cap() {
            let halvings = (r.env_steps - 3000) as f64 / 1000.0;
            let want = (0.4 * 0.5f64.powf(halvings)).max(0.15);
            assert!((cap - want).abs() < 1e-12, "cap {cap}, want {want}");
            // The last gradient step of the episode came after its last
            // environment step, so under the cap of now.
            assert!(
                r.sigma() <= cap * 1.000_01,
                "σ {} above cap {cap}",
                r.sigma()
            );
            seen_cap = true;
        }
    }
    assert!(seen_cap);
    assert!(
        (r.sigma() - 0.15).abs() < 1e-3,
        "σ ends at the floor, got {}",
        r.sigma()
    );
    // Without annealing the same run keeps a freely learned σ above the floor.
    let mut free = Racer::new(Config {
        sigma_anneal_start: None,
        ..cfg
    })
    .unwrap();
    while free.env_steps < 7000 {
        free.run_episode().unwrap();
    }
    assert!(free.sigma() > 0.3, "free σ {}", free.sigma());
}

/// A memory no longer than the warm-up (here equal to it) never holds
/// exactly `warmup_steps` transitions again after its first eviction; the
/// warm-up still ends with the episode that passes it, as for a longer
/// memory.
#[test]
fn a_memory_as_long_as_the_warmup_starts_learning_after_it() {
    let cfg = Config {
        shared: Shared {
            warmup_steps: 1024,
            ..tiny(5).shared
        },
        memory_size: Some(1024),
        ..tiny(5)
    };
    let mut r = Racer::new(cfg).unwrap();
    let mut passed = None;
    while r.episodes < 40 {
        let before = r.env_steps;
        r.run_episode().unwrap();
        if passed.is_none() && r.env_steps >= 1024 {
            passed = Some(r.episodes);
            assert!(before < 1024);
            assert!(r.memory.total <= 1024, "{}", r.memory.total);
        }
        if passed.is_some_and(|p| r.episodes == p + 1) {
            assert!(
                r.grad_steps > 0,
                "no gradient step in the episode after the warm-up"
            );
            return;
        }
    }
    panic!("the warm-up did not end within 40 episodes: {passed:?}");
}
