//! The C ABI from Rust: every `DecodeError` reaches C as its documented
//! status, corrupt blobs are refused without a crash, misuse is reported,
//! and the controller step gives `policy_runtime::Controller`'s bits.

use glider_core::State;
use policy_runtime::*;
use policy_runtime_capi::*;
use std::mem::MaybeUninit;

fn time_policy() -> AlignedBytes {
    AlignedBytes::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/time-b0.1-r200.policy"
    ))
    .unwrap()
}

fn validate(bytes: &[u8]) -> (GliderStatus, Box<GliderPolicy>) {
    // Garbage storage, as C would hand over.
    let mut p = Box::new(GliderPolicy {
        storage: [0xa5a5_a5a5_a5a5_a5a5; GLIDER_POLICY_STORAGE_WORDS],
    });
    let st = unsafe { glider_policy_validate(bytes.as_ptr(), bytes.len(), &mut *p) };
    (st, p)
}

#[test]
fn every_decode_error_has_its_documented_status() {
    let table = [
        (DecodeError::Truncated, GliderStatus::Truncated, 1),
        (DecodeError::BadMagic, GliderStatus::BadMagic, 2),
        (
            DecodeError::UnsupportedVersion { found: 2 },
            GliderStatus::UnsupportedVersion,
            3,
        ),
        (DecodeError::Malformed, GliderStatus::Malformed, 4),
        (
            DecodeError::TrailingBytes { extra: 1 },
            GliderStatus::TrailingBytes,
            5,
        ),
        (
            DecodeError::BadChecksum {
                stored: 1,
                computed: 2,
            },
            GliderStatus::BadChecksum,
            6,
        ),
        (DecodeError::NameTooLong, GliderStatus::NameTooLong, 7),
        (
            DecodeError::InvalidArchitecture(ArchError::ZeroSize),
            GliderStatus::InvalidArchitecture,
            8,
        ),
        (
            DecodeError::WrongParamCount {
                expected: 1,
                found_bytes: 0,
            },
            GliderStatus::WrongParamCount,
            9,
        ),
        (
            DecodeError::ArchitectureMismatch,
            GliderStatus::ArchitectureMismatch,
            10,
        ),
        (DecodeError::Misaligned, GliderStatus::Misaligned, 11),
        (
            DecodeError::NonFinite { index: 0 },
            GliderStatus::NonFinite,
            12,
        ),
    ];
    for (e, status, code) in table {
        assert_eq!(decode_status(&e), status, "{e:?}");
        assert_eq!(status as u32, code, "{e:?}");
        // The header documents the same value.
        let header = include_str!("../include/glider_policy.h");
        let name = format!("{status:?}");
        let mut c = String::from("GLIDER_STATUS_");
        for (i, ch) in name.chars().enumerate() {
            if ch.is_uppercase() && i > 0 {
                c.push('_');
            }
            c.push(ch.to_ascii_uppercase());
        }
        assert!(header.contains(&format!("{c} = {code},")), "{c} = {code}");
        let msg = unsafe { std::ffi::CStr::from_ptr(glider_status_message(code)) };
        assert!(!msg.to_bytes().is_empty());
    }
    for (e, status, code) in [
        (StateError::NonFinite, GliderStatus::NonFiniteState, 32),
        (StateError::OutOfRange, GliderStatus::StateOutOfRange, 33),
        (
            StateError::NonFiniteAction,
            GliderStatus::NonFiniteAction,
            34,
        ),
    ] {
        assert_eq!(state_status(&e), status, "{e:?}");
        assert_eq!(status as u32, code, "{e:?}");
    }
    // Codes are distinct.
    let mut codes: Vec<u32> = GliderStatus::ALL.iter().map(|s| *s as u32).collect();
    codes.dedup();
    assert_eq!(codes.len(), GliderStatus::ALL.len());
}

#[test]
fn real_defects_reach_c_as_their_status() {
    let good = time_policy();
    let b = good.as_bytes();
    assert_eq!(validate(b).0, GliderStatus::Ok);
    let fix_crc = |mut v: Vec<u8>| {
        let n = v.len() - 4;
        let crc = crc32(&v[..n]);
        v[n..].copy_from_slice(&crc.to_le_bytes());
        AlignedBytes::new(&v)
    };
    assert_eq!(validate(&b[..10]).0, GliderStatus::Truncated);
    let mut v = b.to_vec();
    v[0] = b'X';
    assert_eq!(
        validate(AlignedBytes::new(&v).as_bytes()).0,
        GliderStatus::BadMagic
    );
    let mut v = b.to_vec();
    v[4] = 9;
    assert_eq!(
        validate(fix_crc(v).as_bytes()).0,
        GliderStatus::UnsupportedVersion
    );
    let mut v = b.to_vec();
    v[10] = 7; // activation tag
    assert_eq!(validate(fix_crc(v).as_bytes()).0, GliderStatus::Malformed);
    let mut v = b.to_vec();
    v.push(0);
    assert_eq!(
        validate(AlignedBytes::new(&v).as_bytes()).0,
        GliderStatus::TrailingBytes
    );
    let mut v = b.to_vec();
    v[300] ^= 1;
    assert_eq!(
        validate(AlignedBytes::new(&v).as_bytes()).0,
        GliderStatus::BadChecksum
    );
    let mut v = b.to_vec();
    v[7] = 0; // first hidden width 0
    assert_eq!(
        validate(fix_crc(v).as_bytes()).0,
        GliderStatus::InvalidArchitecture
    );
    let mut v = b.to_vec();
    v[7] = 0x3f; // first hidden width 63
    assert_eq!(
        validate(fix_crc(v).as_bytes()).0,
        GliderStatus::WrongParamCount
    );
    let mut shifted = vec![0u8; b.len() + 1];
    shifted[1..].copy_from_slice(b);
    let s = AlignedBytes::new(&shifted);
    assert_eq!(validate(&s.as_bytes()[1..]).0, GliderStatus::Misaligned);
    let view = PolicyView::from_bytes(b).unwrap();
    let mut spec = PolicySpec::from_view(&view);
    spec.weights[0] = 0.0;
    let mut v = encode(&spec).unwrap();
    let at = v.len() - 4 - 4 * (spec.mean.len() + spec.scale.len() + spec.weights.len())
        + 4 * (spec.mean.len() + spec.scale.len());
    v[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(validate(fix_crc(v).as_bytes()).0, GliderStatus::NonFinite);
    // A failed validation leaves the storage unusable.
    let (st, p) = validate(&b[..100]);
    assert_eq!(st, GliderStatus::Truncated);
    assert_eq!(unsafe { glider_policy_scratch_len(&*p) }, 0);
    let mut arch = MaybeUninit::<GliderArch>::uninit();
    assert_eq!(
        unsafe { glider_policy_arch(&*p, arch.as_mut_ptr()) },
        GliderStatus::NotInitialised
    );
}

#[test]
fn corrupt_blobs_are_refused_never_crash() {
    let good = time_policy();
    let b = good.as_bytes();
    // Every truncation.
    for n in (0..b.len()).step_by(7) {
        assert_ne!(validate(&b[..n]).0, GliderStatus::Ok, "length {n}");
    }
    // A bit flip at a spread of offsets (header, parameters, CRC).
    for at in (0..b.len()).step_by(13) {
        let mut v = b.to_vec();
        v[at] ^= 1 << (at % 8);
        assert_ne!(
            validate(AlignedBytes::new(&v).as_bytes()).0,
            GliderStatus::Ok,
            "byte {at}"
        );
    }
    // Garbage.
    let mut x = 0x1234_5678u32;
    for len in [0usize, 3, 4, 5, 17, 100, 1000] {
        let v: Vec<u8> = (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                x as u8
            })
            .collect();
        assert_ne!(
            validate(AlignedBytes::new(&v).as_bytes()).0,
            GliderStatus::Ok
        );
        let mut g = v.clone();
        if g.len() >= 4 {
            g[..4].copy_from_slice(b"GLPF");
        }
        assert_ne!(
            validate(AlignedBytes::new(&g).as_bytes()).0,
            GliderStatus::Ok
        );
    }
    // NULL pointers.
    let mut p = MaybeUninit::<GliderPolicy>::uninit();
    assert_eq!(
        unsafe { glider_policy_validate(std::ptr::null(), 0, p.as_mut_ptr()) },
        GliderStatus::NullPointer
    );
    assert_eq!(
        unsafe { glider_policy_validate(b.as_ptr(), b.len(), std::ptr::null_mut()) },
        GliderStatus::NullPointer
    );
}

#[test]
fn controller_step_is_the_runtime_controllers() {
    let file = time_policy();
    let (st, p) = validate(file.as_bytes());
    assert_eq!(st, GliderStatus::Ok);
    let ctl = Controller::<64, 64, 64, 1>::from_bytes(file.as_bytes()).unwrap();
    let need = unsafe { glider_policy_scratch_len(&*p) };
    assert_eq!(need, 7 + 2 * 64 + 1);
    let mut scratch = vec![0.0f32; need];
    let mut arch = MaybeUninit::<GliderArch>::uninit();
    assert_eq!(
        unsafe { glider_policy_arch(&*p, arch.as_mut_ptr()) },
        GliderStatus::Ok
    );
    let arch = unsafe { arch.assume_init() };
    assert_eq!((arch.inputs, arch.outputs, arch.n_hidden), (7, 1, 3));
    assert_eq!(&arch.hidden[..4], &[64, 64, 64, 0]);
    assert_eq!(arch.macs, 7 * 64 + 64 * 64 * 2 + 64);
    let mut md = MaybeUninit::<GliderMetadata>::uninit();
    assert_eq!(
        unsafe { glider_policy_metadata(&*p, md.as_mut_ptr()) },
        GliderStatus::Ok
    );
    let md = unsafe { md.assume_init() };
    let m = ctl.policy().metadata();
    assert_eq!(
        (md.beta, md.rho, md.dt, md.seed),
        (m.beta, m.rho, m.dt, m.seed)
    );
    assert_eq!(md.has_eval, 1);
    assert_eq!(md.eval_t, m.eval.unwrap().t);
    let name = unsafe { std::ffi::CStr::from_ptr(md.name.as_ptr()) };
    assert_eq!(name.to_str().unwrap(), ctl.policy().name());

    for k in 0..200 {
        let t = k as f64 * 0.173;
        let s64 = State {
            x: 90.0 * (t * 0.11).sin(),
            y: -30.0 * (t * 0.07).cos(),
            theta: 7.0 * (t * 0.31).sin(),
            u: (t * 0.5).cos(),
            v: 0.3 * (t * 0.9).sin(),
            w: 0.2 * (t * 1.3).cos(),
        };
        let s32 = s64.cast::<f32>();
        let want = ctl.torque(&s32).unwrap();
        let c32 = GliderState {
            x: s32.x,
            y: s32.y,
            theta: s32.theta,
            u: s32.u,
            v: s32.v,
            w: s32.w,
        };
        let mut tau = f32::NAN;
        let st = unsafe {
            glider_controller_torque(&*p, &c32, scratch.as_mut_ptr(), scratch.len(), &mut tau)
        };
        assert_eq!(st, GliderStatus::Ok);
        assert_eq!(tau.to_bits(), want.to_bits());
        let c64 = GliderStateF64 {
            x: s64.x,
            y: s64.y,
            theta: s64.theta,
            u: s64.u,
            v: s64.v,
            w: s64.w,
        };
        let mut tau64 = f32::NAN;
        let st = unsafe {
            glider_controller_torque_f64(&*p, &c64, scratch.as_mut_ptr(), scratch.len(), &mut tau64)
        };
        assert_eq!(st, GliderStatus::Ok);
        assert_eq!(tau64.to_bits(), want.to_bits());
        let mut obs = [0.0f32; 7];
        assert_eq!(
            unsafe { glider_observation(&c32, obs.as_mut_ptr()) },
            GliderStatus::Ok
        );
        assert_eq!(obs.map(f32::to_bits), observation(&s32).map(f32::to_bits));
        let mut tau_obs = f32::NAN;
        let st = unsafe {
            glider_controller_torque_from_observation(
                &*p,
                obs.as_ptr(),
                scratch.as_mut_ptr(),
                scratch.len(),
                &mut tau_obs,
            )
        };
        assert_eq!(st, GliderStatus::Ok);
        assert_eq!(tau_obs.to_bits(), want.to_bits());
    }
    // Refused states: no torque written, the controller's StateError.
    for (bad, status) in [
        (f32::NAN, GliderStatus::NonFiniteState),
        (f32::INFINITY, GliderStatus::NonFiniteState),
        (2.0e6, GliderStatus::StateOutOfRange),
    ] {
        let s = GliderState {
            theta: bad,
            ..GliderState::default()
        };
        let mut tau = 7.0f32;
        let st = unsafe {
            glider_controller_torque(&*p, &s, scratch.as_mut_ptr(), scratch.len(), &mut tau)
        };
        assert_eq!(st, status);
        assert_eq!(tau, 7.0);
        assert_eq!(
            state_status(&ctl.torque(&s.into()).unwrap_err()),
            status,
            "the same refusal as the Rust controller"
        );
        let mut obs = [0.5f32; 7];
        obs[3] = bad;
        let st = unsafe {
            glider_controller_torque_from_observation(
                &*p,
                obs.as_ptr(),
                scratch.as_mut_ptr(),
                scratch.len(),
                &mut tau,
            )
        };
        assert_eq!(st, status);
    }
    let big = GliderStateF64 {
        x: 1.0e300,
        ..GliderStateF64::default()
    };
    let mut tau = 7.0f32;
    let st = unsafe {
        glider_controller_torque_f64(&*p, &big, scratch.as_mut_ptr(), scratch.len(), &mut tau)
    };
    assert_eq!(st, GliderStatus::NonFiniteState);
    // Misuse.
    let s = GliderState::default();
    let mut tau = 0.0f32;
    assert_eq!(
        unsafe { glider_controller_torque(&*p, &s, scratch.as_mut_ptr(), need - 1, &mut tau) },
        GliderStatus::ScratchTooSmall
    );
    assert_eq!(
        unsafe { glider_controller_torque(&*p, &s, std::ptr::null_mut(), need, &mut tau) },
        GliderStatus::NullPointer
    );
    assert_eq!(
        unsafe {
            glider_controller_torque(std::ptr::null(), &s, scratch.as_mut_ptr(), need, &mut tau)
        },
        GliderStatus::NullPointer
    );
}

#[test]
fn a_policy_without_seven_inputs_is_not_a_controller() {
    let spec = PolicySpec {
        arch: Arch::new(2, &[2], Activation::Softsign, 1).unwrap(),
        mean: vec![0.0; 2],
        scale: vec![1.0; 2],
        weights: vec![0.5; 2 * 3 + 3],
        metadata: Metadata {
            beta: 0.1,
            rho: 200.0,
            objective: Objective::Time,
            dt: 0.5,
            substeps: 100,
            seed: 1,
            training_steps: 0,
            eval: None,
        },
        name: "two".into(),
    };
    let file = AlignedBytes::new(&encode(&spec).unwrap());
    let (st, p) = validate(file.as_bytes());
    assert_eq!(st, GliderStatus::Ok);
    let mut scratch = [0.0f32; 16];
    let mut tau = 0.0f32;
    let s = GliderState::default();
    assert_eq!(
        unsafe { glider_controller_torque(&*p, &s, scratch.as_mut_ptr(), 16, &mut tau) },
        GliderStatus::NotAController
    );
}

#[test]
fn versions() {
    let v = unsafe { std::ffi::CStr::from_ptr(glider_library_version()) };
    assert_eq!(v.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    assert_eq!(glider_format_version(), FORMAT_VERSION);
    assert_eq!(GLIDER_FORMAT_VERSION, FORMAT_VERSION);
}
