//! The policy file: exact bytes, round trip, and rejection of every defect.

mod common;

use common::{aligned, example_spec, EXAMPLE_BYTES};
use policy_runtime::*;
use proptest::prelude::*;

type Example<'a> = Policy2<'a, 2, 2, 2, 1>;

#[test]
fn example_encodes_to_the_documented_bytes() {
    let bytes = encode(&example_spec()).unwrap();
    assert_eq!(bytes, EXAMPLE_BYTES);
    assert_eq!(
        encoded_len(&example_spec().parts()).unwrap(),
        EXAMPLE_BYTES.len()
    );
    // The committed golden file is the same.
    assert_eq!(&bytes[..], include_bytes!("data/example.glpf"));
    // The parameter block starts at offset 84, a multiple of 4.
    assert_eq!(&bytes[84..88], &1.0f32.to_le_bytes());
    // The CRC is zlib's CRC-32 of everything before it.
    let crc = crc32(&bytes[..160]);
    assert_eq!(crc, 0x88ed_74af);
    assert_eq!(&bytes[160..], &crc.to_le_bytes());
}

#[test]
fn round_trip() {
    let spec = example_spec();
    let buf = aligned(&spec);
    let view = PolicyView::from_bytes(buf.as_bytes()).unwrap();
    assert_eq!(PolicySpec::from_view(&view), spec);
    assert_eq!(view.name(), "example");
    assert_eq!(view.mean(), &[1.0, -1.0]);
    assert_eq!(view.scale(), &[0.5, 2.0]);
    assert_eq!(view.weights(), &spec.weights[..]);
    assert_eq!(view.arch().hidden(), &[2, 2]);
    let policy = Example::from_bytes(buf.as_bytes()).unwrap();
    assert_eq!(policy.metadata(), &spec.metadata);
    assert_eq!(policy.name(), "example");
    assert_eq!(policy.activation(), Activation::Softsign);
}

#[test]
fn include_policy_aligns_flash_data() {
    static BYTES: &[u8] = include_policy!("data/example.glpf");
    assert_eq!(BYTES.as_ptr() as usize % 4, 0);
    let policy = Example::from_bytes(BYTES).unwrap();
    // x = (3, 0): hand-computed in tests/forward.rs, 2.25.
    assert_eq!(policy.forward(&[3.0, 0.0]), [2.25]);
}

#[test]
fn every_truncation_is_truncated() {
    let buf = aligned(&example_spec());
    let bytes = buf.as_bytes();
    for n in 0..bytes.len() {
        assert_eq!(
            PolicyView::from_bytes(&bytes[..n]).unwrap_err(),
            DecodeError::Truncated,
            "length {n}"
        );
    }
}

#[test]
fn trailing_bytes_are_rejected() {
    let mut bytes = EXAMPLE_BYTES.to_vec();
    bytes.extend_from_slice(&[0, 0]);
    let buf = AlignedBytes::new(&bytes);
    assert_eq!(
        PolicyView::from_bytes(buf.as_bytes()).unwrap_err(),
        DecodeError::TrailingBytes { extra: 2 }
    );
}

#[test]
fn every_single_bit_flip_is_rejected() {
    for byte in 0..EXAMPLE_BYTES.len() {
        for bit in 0..8 {
            let mut bytes = EXAMPLE_BYTES;
            bytes[byte] ^= 1 << bit;
            let buf = AlignedBytes::new(&bytes);
            let r = PolicyView::from_bytes(buf.as_bytes()).map(|_| ());
            assert!(r.is_err(), "flip of bit {bit} of byte {byte} accepted");
            if byte < 4 {
                assert_eq!(r.unwrap_err(), DecodeError::BadMagic);
            }
            if byte >= 160 {
                assert!(matches!(r, Err(DecodeError::BadChecksum { .. })));
            }
        }
    }
}

/// Re-encodes the example after `edit` and fixes up the CRC, so that the
/// defect under test is the only one.
fn with_crc(mut bytes: Vec<u8>) -> AlignedBytes {
    let n = bytes.len() - 4;
    let crc = crc32(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
    AlignedBytes::new(&bytes)
}

#[test]
fn each_defect_has_its_own_error() {
    let decode = |b: &AlignedBytes| PolicyView::from_bytes(b.as_bytes()).map(|_| ());

    let mut wrong_version = EXAMPLE_BYTES.to_vec();
    wrong_version[4] = 2;
    assert_eq!(
        decode(&with_crc(wrong_version)),
        Err(DecodeError::UnsupportedVersion { found: 2 })
    );

    let mut wrong_magic = EXAMPLE_BYTES.to_vec();
    wrong_magic[..4].copy_from_slice(b"GLPX");
    assert_eq!(decode(&with_crc(wrong_magic)), Err(DecodeError::BadMagic));

    let mut bad_crc = EXAMPLE_BYTES.to_vec();
    bad_crc[163] ^= 0xff;
    assert!(matches!(
        decode(&AlignedBytes::new(&bad_crc)),
        Err(DecodeError::BadChecksum { stored, computed }) if computed == 0x88ed_74af && stored != computed
    ));

    // Non-finite parameter: the first weight of layer 1 (parameter 4).
    let mut nan = EXAMPLE_BYTES.to_vec();
    nan[100..104].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(
        decode(&with_crc(nan)),
        Err(DecodeError::NonFinite { index: 4 })
    );
    let mut inf = EXAMPLE_BYTES.to_vec();
    inf[84..88].copy_from_slice(&f32::INFINITY.to_le_bytes());
    assert_eq!(
        decode(&with_crc(inf)),
        Err(DecodeError::NonFinite { index: 0 })
    );

    // A nonzero padding byte.
    let mut pad = EXAMPLE_BYTES.to_vec();
    pad[82] = 1;
    assert_eq!(decode(&with_crc(pad)), Err(DecodeError::Malformed));

    // Unknown activation tag.
    let mut act = EXAMPLE_BYTES.to_vec();
    act[9] = 9;
    assert_eq!(decode(&with_crc(act)), Err(DecodeError::Malformed));

    // A hidden width of zero.
    let mut zero = EXAMPLE_BYTES.to_vec();
    zero[7] = 0;
    assert_eq!(
        decode(&with_crc(zero)),
        Err(DecodeError::InvalidArchitecture(ArchError::ZeroSize))
    );

    // A wider first layer: the parameter block is now too short. 2→3→2→1
    // needs 2·2 (standardisation) + 3·3 + 2·4 + 1·3 = 24 f32.
    let mut wide = EXAMPLE_BYTES.to_vec();
    wide[7] = 3;
    assert_eq!(
        decode(&with_crc(wide)),
        Err(DecodeError::WrongParamCount {
            expected: 24,
            found_bytes: 76
        })
    );

    // Misaligned in memory: the same bytes one address further on.
    let mut shifted = vec![0u8; EXAMPLE_BYTES.len() + 1];
    shifted[1..].copy_from_slice(&EXAMPLE_BYTES);
    let buf = AlignedBytes::new(&shifted);
    assert_eq!(
        PolicyView::from_bytes(&buf.as_bytes()[1..]).map(|_| ()),
        Err(DecodeError::Misaligned)
    );
}

#[test]
fn long_names_are_rejected() {
    let mut spec = example_spec();
    spec.name = "n".repeat(MAX_NAME_LEN);
    let buf = aligned(&spec);
    assert_eq!(
        PolicyView::from_bytes(buf.as_bytes()).unwrap().name().len(),
        MAX_NAME_LEN
    );
    spec.name.push('n');
    assert_eq!(encode(&spec), Err(EncodeError::NameTooLong));
    // A foreign encoder's 65-byte name: splice it in by hand.
    let mut bytes = EXAMPLE_BYTES[..73].to_vec();
    bytes.push(65);
    bytes.extend_from_slice(&[b'n'; 65]);
    // pad so that the parameters stay 4-aligned: 73 + 1 + 65 = 139, + pad
    // field (1 + p) + length byte (1) must be ≡ 0 mod 4 → p = 3.
    bytes.extend_from_slice(&[3, 0, 0, 0]);
    bytes.extend_from_slice(&EXAMPLE_BYTES[83..]);
    assert_eq!(bytes.len() % 4, 0);
    let buf = with_crc(bytes);
    assert_eq!(
        PolicyView::from_bytes(buf.as_bytes()).map(|_| ()),
        Err(DecodeError::NameTooLong)
    );
}

#[test]
fn compiled_architecture_must_match() {
    let buf = aligned(&example_spec());
    let b = buf.as_bytes();
    assert!(Policy2::<2, 2, 2, 1>::from_bytes(b).is_ok());
    let mismatch = Err(DecodeError::ArchitectureMismatch);
    assert_eq!(Policy2::<2, 2, 3, 1>::from_bytes(b).map(|_| ()), mismatch);
    assert_eq!(Policy2::<3, 2, 2, 1>::from_bytes(b).map(|_| ()), mismatch);
    assert_eq!(Policy2::<2, 2, 2, 2>::from_bytes(b).map(|_| ()), mismatch);
    assert_eq!(
        Policy3::<2, 2, 2, 2, 1>::from_bytes(b).map(|_| ()),
        mismatch
    );
    assert_eq!(Policy::<2, 2, 0, 0, 1>::from_bytes(b).map(|_| ()), mismatch);
}

#[test]
fn encoder_rejects_bad_specs() {
    let mut spec = example_spec();
    spec.weights.pop();
    assert_eq!(encode(&spec), Err(EncodeError::WrongParamCount));
    let mut spec = example_spec();
    spec.scale[1] = f32::NAN;
    assert_eq!(encode(&spec), Err(EncodeError::NonFinite { index: 3 }));
    let spec = example_spec();
    let mut small = [0u8; 100];
    assert_eq!(
        encode_into(&spec.parts(), &mut small),
        Err(EncodeError::BufferTooSmall { needed: 164 })
    );
    assert_eq!(
        Arch::new(0, &[2], Activation::Tanh, 1),
        Err(ArchError::ZeroSize)
    );
    assert_eq!(
        Arch::new(1, &[1; MAX_HIDDEN_LAYERS + 1], Activation::Tanh, 1),
        Err(ArchError::TooManyLayers)
    );
    assert_eq!(
        Arch::new(u32::MAX, &[u32::MAX, u32::MAX], Activation::Tanh, u32::MAX),
        Err(ArchError::TooLarge)
    );
}

#[test]
fn error_messages_are_readable() {
    let e = DecodeError::UnsupportedVersion { found: 9 };
    assert_eq!(
        e.to_string(),
        "unsupported policy format version 9 (this build reads 1)"
    );
    assert!(DecodeError::BadChecksum {
        stored: 1,
        computed: 2
    }
    .to_string()
    .contains("0x00000001"));
}

fn arb_spec() -> impl Strategy<Value = PolicySpec> {
    (
        1u32..5,
        prop::collection::vec(1u32..6, 0..4),
        prop::sample::select(vec![
            Activation::Softsign,
            Activation::Tanh,
            Activation::Relu,
        ]),
        1u32..3,
        any::<u64>(),
        "[a-z ]{0,64}",
    )
        .prop_flat_map(|(i, h, act, o, seed, name)| {
            let arch = Arch::new(i, &h, act, o).unwrap();
            let n = arch.weight_count();
            let ni = arch.inputs();
            (
                Just(arch),
                prop::collection::vec(-10.0f32..10.0, ni),
                prop::collection::vec(0.01f32..10.0, ni),
                prop::collection::vec(-2.0f32..2.0, n),
                Just(seed),
                Just(name),
            )
        })
        .prop_map(|(arch, mean, scale, weights, seed, name)| PolicySpec {
            arch,
            mean,
            scale,
            weights,
            metadata: Metadata {
                seed,
                eval: None,
                ..example_spec().metadata
            },
            name,
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn random_specs_round_trip(spec in arb_spec()) {
        let buf = aligned(&spec);
        let view = PolicyView::from_bytes(buf.as_bytes()).unwrap();
        prop_assert_eq!(PolicySpec::from_view(&view), spec);
    }

    #[test]
    fn garbage_is_an_error_not_a_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let buf = AlignedBytes::new(&bytes);
        prop_assert!(PolicyView::from_bytes(buf.as_bytes()).is_err());
    }

    #[test]
    fn garbage_after_a_valid_prefix_is_an_error(
        cut in 5usize..160,
        tail in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        let mut bytes = EXAMPLE_BYTES[..cut].to_vec();
        bytes.extend_from_slice(&tail);
        let buf = AlignedBytes::new(&bytes);
        let _ = PolicyView::from_bytes(buf.as_bytes()); // must not panic
        // With a correct CRC the structure checks alone must hold up.
        if bytes.len() >= 4 {
            let fixed = with_crc(bytes);
            let _ = PolicyView::from_bytes(fixed.as_bytes());
        }
    }

    #[test]
    fn any_byte_change_is_rejected(at in 0usize..164, xor in 1u8..=255) {
        let mut bytes = EXAMPLE_BYTES;
        bytes[at] ^= xor;
        let buf = AlignedBytes::new(&bytes);
        prop_assert!(PolicyView::from_bytes(buf.as_bytes()).is_err());
    }
}
