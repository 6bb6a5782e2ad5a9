//! The register-blocked forward pass that the firmware's measurement image
//! times (`firmware/qemu-cortex-m4/src/blocked.rs`, a proposal for
//! policy-runtime's dense kernel) gives the bits of `Policy::forward` on
//! many inputs and several shapes, so its instruction count is a figure for
//! the same outputs.

#[path = "../../firmware/qemu-cortex-m4/src/blocked.rs"]
#[allow(dead_code)]
mod blocked;

use policy_runtime::{
    encode, Activation, AlignedBytes, Arch, Metadata, Objective, Policy, PolicySpec, PolicyView,
};

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 40) as f32) / 8_388_608.0 - 1.0
    }
}

fn spec(hidden: &[u32], act: Activation, seed: u64) -> PolicySpec {
    let arch = Arch::new(7, hidden, act, 1).expect("valid arch");
    let mut rng = Lcg(seed);
    let weights = (0..arch.weight_count()).map(|_| rng.next()).collect();
    PolicySpec {
        arch,
        mean: (0..7).map(|_| rng.next()).collect(),
        scale: (0..7).map(|_| 1.0 + rng.next()).collect(),
        weights,
        metadata: Metadata {
            beta: 0.1,
            rho: 200.0,
            objective: Objective::Time,
            dt: 0.5,
            substeps: 100,
            seed,
            training_steps: 0,
            eval: None,
        },
        name: "blocked-kernel test".into(),
    }
}

fn check<const H1: usize, const H2: usize, const H3: usize>(act: Activation, seed: u64) {
    let hidden: Vec<u32> = [H1, H2, H3]
        .iter()
        .filter(|&&h| h > 0)
        .map(|&h| h as u32)
        .collect();
    let file = AlignedBytes::new(&encode(&spec(&hidden, act, seed)).expect("encode"));
    let view = PolicyView::from_bytes(file.as_bytes()).expect("decode");
    let policy = Policy::<7, H1, H2, H3, 1>::from_view(&view).expect("sizes");
    let mut rng = Lcg(seed ^ 0xABCD);
    for n in 0..2000 {
        let scale = [1.0, 10.0, 100.0][n % 3];
        let x: [f32; 7] = core::array::from_fn(|_| scale * rng.next());
        let want = policy.forward(&x)[0];
        let got = blocked::forward(&view, &x);
        assert_eq!(
            got.to_bits(),
            want.to_bits(),
            "{hidden:?} {act:?}: input {x:?}: blocked {got} vs Policy::forward {want}"
        );
    }
}

#[test]
fn blocked_forward_equals_policy_forward_bit_for_bit() {
    check::<128, 128, 128>(Activation::Softsign, 1);
    check::<64, 64, 0>(Activation::Tanh, 2);
    check::<30, 13, 5>(Activation::Relu, 3);
    check::<5, 0, 0>(Activation::Softsign, 4);
}
