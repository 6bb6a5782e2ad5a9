use super::*;

fn wire(f: &Frame<'_>) -> ([u8; MAX_FRAME], usize) {
    let mut out = [0u8; MAX_FRAME];
    let n = f.encode(&mut out).unwrap();
    (out, n)
}

fn back<'a>(bytes: &[u8], scratch: &'a mut [u8; MAX_PAYLOAD]) -> Result<Frame<'a>, LinkError> {
    assert_eq!(bytes.last(), Some(&0));
    decode(&bytes[..bytes.len() - 1], scratch)
}

fn all_messages(data: &[u8]) -> [Message<'_>; 11] {
    [
        Message::State([1.0, -2.5, 0.0, f32::NAN, 1e6, -0.0]),
        Message::StatusRequest,
        Message::Reset,
        Message::UploadBegin { len: 35_000 },
        Message::UploadChunk { offset: 128, data },
        Message::UploadCommit { crc: 0xDEAD_BEEF },
        Message::Torque {
            tau: -0.75,
            mode: mode::HELD,
            cycles: 123_456,
        },
        Message::Status(Status {
            flags: status_flags::UPLOADED,
            policy_crc: 0x1234_5678,
            policy_len: 35_660,
            steps: 42,
            last_cycles: 99,
            peak_stack: 1024,
            capacity: 40_960,
        }),
        Message::UploadAck { next: 256 },
        Message::Accepted {
            crc: 0xCAFE_F00D,
            len: 35_660,
        },
        Message::Error {
            code: ErrorCode::Crc as u8,
            detail: 7,
        },
    ]
}

#[test]
fn every_message_round_trips() {
    let data: [u8; MAX_CHUNK] = core::array::from_fn(|i| i as u8);
    for msg in all_messages(&data) {
        for seq in [0u16, 1, 0x00FF, 0xFFFF] {
            let f = Frame { seq, msg };
            let (out, n) = wire(&f);
            assert!(n <= MAX_FRAME);
            assert!(!out[..n - 1].contains(&0));
            let mut s = [0u8; MAX_PAYLOAD];
            let g = back(&out[..n], &mut s).unwrap();
            // NaN != NaN: compare the encodings.
            let (out2, n2) = wire(&g);
            assert_eq!(&out[..n], &out2[..n2], "{msg:?}");
            assert_eq!(g.seq, seq);
            assert_eq!(g.msg.kind(), msg.kind());
        }
    }
}

#[test]
fn the_documented_state_frame() {
    // docs/hil-protocol.md, "Worked example".
    let f = Frame {
        seq: 1,
        msg: Message::State([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    };
    let (out, n) = wire(&f);
    let mut p = [0u8; 32];
    p[..4].copy_from_slice(&[0x01, 0x01, 0x01, 0x00]);
    let crc = crc32(&p[..28]);
    p[28..].copy_from_slice(&crc.to_le_bytes());
    let mut expect = [0u8; 40];
    let m = cobs::encode(&p, &mut expect).unwrap();
    expect[m] = 0;
    assert_eq!(&out[..n], &expect[..m + 1]);
    assert_eq!(crc, 0x0854_3722, "{crc:#010x}");
    let mut documented = [0x01u8; 34];
    documented[0] = 0x04;
    documented[28..].copy_from_slice(&[0x05, 0x22, 0x37, 0x54, 0x08, 0x00]);
    assert_eq!(&out[..n], &documented[..]);
}

#[test]
fn every_single_bit_flip_is_detected() {
    let f = Frame {
        seq: 9,
        msg: Message::State([31.5, -18.25, 2.1, 1.3, -0.2, 0.15]),
    };
    let (out, n) = wire(&f);
    for i in 0..n - 1 {
        for bit in 0..8 {
            let mut bad = out;
            bad[i] ^= 1 << bit;
            let mut s = [0u8; MAX_PAYLOAD];
            // A flip that makes a 0x00 splits the frame: the first piece
            // must still be refused.
            let end = bad[..n - 1].iter().position(|&b| b == 0).unwrap_or(n - 1);
            assert!(decode(&bad[..end], &mut s).is_err(), "byte {i} bit {bit}");
        }
    }
}

#[test]
fn truncated_frames_are_refused() {
    let f = Frame {
        seq: 3,
        msg: Message::State([1.0; 6]),
    };
    let (out, n) = wire(&f);
    for cut in 0..n - 1 {
        let mut s = [0u8; MAX_PAYLOAD];
        let r = decode(&out[..cut], &mut s);
        assert!(r.is_err(), "cut at {cut}: {r:?}");
    }
    let mut s = [0u8; MAX_PAYLOAD];
    assert_eq!(decode(&[], &mut s), Err(LinkError::Short));
    assert_eq!(decode(&[0x02, 0x01], &mut s), Err(LinkError::Short));
}

#[test]
fn wrong_version_type_and_length_are_refused() {
    let mut s = [0u8; MAX_PAYLOAD];
    let frame_of = |p: &[u8], out: &mut [u8; 64]| {
        let mut q = [0u8; 40];
        q[..p.len()].copy_from_slice(p);
        let crc = crc32(p);
        q[p.len()..p.len() + 4].copy_from_slice(&crc.to_le_bytes());
        cobs::encode(&q[..p.len() + 4], out).unwrap()
    };
    let mut out = [0u8; 64];
    let n = frame_of(&[2, kind::RESET, 0, 0], &mut out);
    assert_eq!(decode(&out[..n], &mut s), Err(LinkError::Version(2)));
    let n = frame_of(&[VERSION, 0x55, 0, 0], &mut out);
    assert_eq!(decode(&out[..n], &mut s), Err(LinkError::UnknownType(0x55)));
    let n = frame_of(&[VERSION, kind::STATE, 0, 0, 1, 2, 3], &mut out);
    assert_eq!(decode(&out[..n], &mut s), Err(LinkError::Length));
    let n = frame_of(&[VERSION, kind::RESET, 0, 0, 1], &mut out);
    assert_eq!(decode(&out[..n], &mut s), Err(LinkError::Length));
    let n = frame_of(&[VERSION, kind::UPLOAD_CHUNK, 0, 0, 1, 2, 3, 4], &mut out);
    assert_eq!(decode(&out[..n], &mut s), Err(LinkError::Length));
}

#[test]
fn chunks_longer_than_the_maximum_are_not_encoded() {
    let data = [1u8; MAX_CHUNK + 1];
    let f = Frame {
        seq: 0,
        msg: Message::UploadChunk {
            offset: 0,
            data: &data,
        },
    };
    let mut out = [0u8; 2 * MAX_FRAME];
    assert_eq!(f.encode(&mut out), Err(LinkError::BufferTooSmall));
    let mut short = [0u8; 8];
    assert_eq!(
        Frame {
            seq: 0,
            msg: Message::Reset
        }
        .encode(&mut short[..5]),
        Err(LinkError::BufferTooSmall)
    );
}

#[test]
fn the_deframer_splits_frames_and_reports_oversized_ones() {
    let a = wire(&Frame {
        seq: 1,
        msg: Message::Reset,
    });
    let b = wire(&Frame {
        seq: 2,
        msg: Message::State([0.5; 6]),
    });
    let mut d = Deframer::<MAX_FRAME>::new();
    let mut seen = 0;
    // Leading delimiters (a resync) are skipped.
    for &byte in [0u8, 0].iter().chain(&a.0[..a.1]).chain(&b.0[..b.1]) {
        if let Some(r) = d.push(byte) {
            let cobs = r.unwrap();
            let mut s = [0u8; MAX_PAYLOAD];
            let f = decode(cobs, &mut s).unwrap();
            seen += 1;
            assert_eq!(f.seq, seen);
        }
    }
    assert_eq!(seen, 2);
    // Garbage longer than the buffer: one Oversized, then back in step.
    let mut oversized = 0;
    for _ in 0..MAX_FRAME + 10 {
        assert!(d.push(0x41).is_none());
    }
    if let Some(Err(LinkError::Oversized)) = d.push(0) {
        oversized += 1;
    }
    assert_eq!(oversized, 1);
    let mut ok = false;
    for &byte in &a.0[..a.1] {
        if let Some(r) = d.push(byte) {
            ok = r.is_ok();
        }
    }
    assert!(ok);
}

#[test]
fn the_sequencer_refuses_repeated_and_out_of_order_requests() {
    let mut s = Sequencer::new();
    assert_eq!(s.accept(500), Ok(()));
    assert_eq!(s.accept(501), Ok(()));
    assert_eq!(s.accept(501), Err(SeqError::Repeated(502)));
    assert_eq!(s.accept(503), Err(SeqError::OutOfOrder(502)));
    assert_eq!(s.accept(400), Err(SeqError::OutOfOrder(502)));
    // A refusal does not move the expected number.
    assert_eq!(s.accept(502), Ok(()));
    s.reset(0xFFFF);
    assert_eq!(s.accept(0), Ok(()), "wraps");
    assert_eq!(s.last(), Some(0));
}

#[test]
fn error_codes_round_trip() {
    for b in 0..=255u8 {
        if let Some(c) = ErrorCode::from_u8(b) {
            assert_eq!(c as u8, b);
            assert!(!c.describe().is_empty());
        }
    }
    assert_eq!(LinkError::Crc.code(), ErrorCode::Crc);
}
