//! # glider-link
//!
//! The hardware-in-the-loop link between a host that simulates the glider
//! and the flight controller that computes its torque (`glider hil`,
//! `firmware/stm32f405`), specified byte by byte in `docs/hil-protocol.md`.
//! `no_std`, no allocation, no panics on data; the one codec for both ends.
//!
//! A frame is a payload
//!
//! ```text
//! version u8 | type u8 | seq u16 LE | body … | CRC-32 LE of all before
//! ```
//!
//! COBS-encoded ([`cobs`]) and ended by one `0x00`. [`Frame::encode`] writes
//! the bytes for the wire; a [`Deframer`] collects received bytes up to
//! the delimiter and [`decode`] checks and parses them. A [`Sequencer`]
//! applies the controller's rule for repeated and out-of-order requests.
#![no_std]
#![warn(missing_docs)]

pub mod cobs;

use policy_runtime::crc32;

/// Protocol version, the first byte of every frame's payload.
pub const VERSION: u8 = 1;
/// Largest data of one [`Message::UploadChunk`].
pub const MAX_CHUNK: usize = 128;
/// Header (version, type, seq) bytes.
pub const HEADER: usize = 4;
/// Trailer (CRC-32) bytes.
pub const TRAILER: usize = 4;
/// Largest body of any message (an upload chunk: offset and data).
pub const MAX_BODY: usize = 4 + MAX_CHUNK;
/// Largest payload: header, body, CRC.
pub const MAX_PAYLOAD: usize = HEADER + MAX_BODY + TRAILER;
/// Largest frame on the wire: COBS of the largest payload and the 0x00.
pub const MAX_FRAME: usize = cobs::max_encoded_len(MAX_PAYLOAD) + 1;
/// Smallest payload: header and CRC, no body.
pub const MIN_PAYLOAD: usize = HEADER + TRAILER;

/// Message type codes (the payload's second byte).
pub mod kind {
    /// Host → controller: the body state, answered by `TORQUE`.
    pub const STATE: u8 = 0x01;
    /// Host → controller: answered by `STATUS`.
    pub const STATUS_REQUEST: u8 = 0x02;
    /// Host → controller: a new flight; answered by `STATUS`.
    pub const RESET: u8 = 0x03;
    /// Host → controller: an upload of `len` bytes starts.
    pub const UPLOAD_BEGIN: u8 = 0x10;
    /// Host → controller: bytes of the upload at an offset.
    pub const UPLOAD_CHUNK: u8 = 0x11;
    /// Host → controller: the upload is whole; validate and swap.
    pub const UPLOAD_COMMIT: u8 = 0x12;
    /// Controller → host: the torque for a `STATE`.
    pub const TORQUE: u8 = 0x81;
    /// Controller → host: the controller's status.
    pub const STATUS: u8 = 0x82;
    /// Controller → host: upload progress.
    pub const UPLOAD_ACK: u8 = 0x90;
    /// Controller → host: the uploaded policy flies now.
    pub const ACCEPTED: u8 = 0x92;
    /// Controller → host: a request was refused.
    pub const ERROR: u8 = 0xEE;
}

/// How a torque was obtained ([`Message::Torque`]'s `mode`).
pub mod mode {
    /// Computed by the policy from this state.
    pub const COMPUTED: u8 = 0;
    /// The state was refused (non-finite or out of range): the last torque
    /// is held.
    pub const HELD: u8 = 1;
    /// Too many refused states in a row: zero torque, latched until `RESET`.
    pub const FAIL_SAFE: u8 = 2;
}

/// Bits of [`Status::flags`].
pub mod status_flags {
    /// The policy flown was uploaded (clear: the one embedded at build time).
    pub const UPLOADED: u8 = 1;
    /// The fail-safe is latched.
    pub const FAIL_SAFE: u8 = 2;
}

/// Why the controller refused a request ([`Message::Error`]'s `code`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
#[repr(u8)]
pub enum ErrorCode {
    /// The CRC-32 does not match (a corrupt or truncated frame).
    Crc = 1,
    /// Not a valid COBS encoding.
    Framing = 2,
    /// Shorter than a header and a CRC.
    Short = 3,
    /// Another protocol version.
    Version = 4,
    /// An unknown message type, or one the controller only sends.
    UnknownType = 5,
    /// A body of the wrong length for its type.
    Length = 6,
    /// Longer than [`MAX_FRAME`].
    Oversized = 7,
    /// The sequence number of the last accepted request, again.
    Repeated = 8,
    /// Neither the next sequence number nor a repeat.
    OutOfOrder = 9,
    /// A chunk or commit without an upload begun.
    UploadNotStarted = 11,
    /// A chunk not at the next offset.
    UploadOffset = 12,
    /// An upload larger than the controller's buffer.
    UploadTooLarge = 13,
    /// A commit before every byte arrived.
    UploadIncomplete = 14,
    /// The commit's CRC differs from the received bytes'.
    UploadCrc = 15,
    /// The policy decoder refused the file (detail: the decoder's reason).
    PolicyRejected = 16,
}

impl ErrorCode {
    /// The code for a wire byte, if known.
    pub fn from_u8(b: u8) -> Option<Self> {
        use ErrorCode::*;
        Some(match b {
            1 => Crc,
            2 => Framing,
            3 => Short,
            4 => Version,
            5 => UnknownType,
            6 => Length,
            7 => Oversized,
            8 => Repeated,
            9 => OutOfOrder,
            11 => UploadNotStarted,
            12 => UploadOffset,
            13 => UploadTooLarge,
            14 => UploadIncomplete,
            15 => UploadCrc,
            16 => PolicyRejected,
            _ => return None,
        })
    }

    /// A short description.
    pub fn describe(self) -> &'static str {
        use ErrorCode::*;
        match self {
            Crc => "frame CRC mismatch",
            Framing => "invalid COBS framing",
            Short => "frame too short",
            Version => "unsupported protocol version",
            UnknownType => "unknown message type",
            Length => "wrong body length",
            Oversized => "frame too long",
            Repeated => "repeated sequence number",
            OutOfOrder => "out-of-order sequence number",
            UploadNotStarted => "no upload in progress",
            UploadOffset => "upload chunk at the wrong offset",
            UploadTooLarge => "upload larger than the controller's buffer",
            UploadIncomplete => "upload committed before it was whole",
            UploadCrc => "upload CRC mismatch",
            PolicyRejected => "policy file rejected",
        }
    }
}

/// The controller's status ([`Message::Status`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Status {
    /// [`status_flags`] bits.
    pub flags: u8,
    /// CRC-32 of the whole policy file flown.
    pub policy_crc: u32,
    /// Its length in bytes.
    pub policy_len: u32,
    /// `STATE` frames answered since the last `RESET`.
    pub steps: u32,
    /// DWT cycle count of the last control step (state → torque). Under
    /// emulation not a measurement.
    pub last_cycles: u32,
    /// Peak stack use so far, bytes.
    pub peak_stack: u32,
    /// Capacity of the upload buffer, bytes.
    pub capacity: u32,
}

/// The body state of a `STATE` frame: x, y, θ, u, v, w as f32.
pub type StateVec = [f32; 6];

/// A message: the type and body of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Message<'a> {
    /// The body state; answered by [`Message::Torque`].
    State(StateVec),
    /// Answered by [`Message::Status`].
    StatusRequest,
    /// Starts a new flight (clears the held torque and the fail-safe) and
    /// resynchronises the sequence numbers; answered by [`Message::Status`].
    Reset,
    /// An upload of `len` bytes begins (any upload in progress is dropped).
    UploadBegin {
        /// The file's length.
        len: u32,
    },
    /// `data` at byte `offset` of the upload.
    UploadChunk {
        /// Where the data goes.
        offset: u32,
        /// 1 to [`MAX_CHUNK`] bytes.
        data: &'a [u8],
    },
    /// The upload is whole: its CRC-32 is `crc`.
    UploadCommit {
        /// CRC-32 of the whole file.
        crc: u32,
    },
    /// The torque.
    Torque {
        /// τ in [−1, 1].
        tau: f32,
        /// [`mode`]: computed, held or fail-safe.
        mode: u8,
        /// DWT cycles of this control step.
        cycles: u32,
    },
    /// The status.
    Status(Status),
    /// Upload progress: the next offset expected.
    UploadAck {
        /// Bytes received so far.
        next: u32,
    },
    /// The uploaded policy was validated and flies from now on.
    Accepted {
        /// CRC-32 of the whole accepted file.
        crc: u32,
        /// Its length.
        len: u32,
    },
    /// A refused request.
    Error {
        /// [`ErrorCode`] as a byte.
        code: u8,
        /// Code-specific detail (e.g. the expected sequence number).
        detail: u32,
    },
}

impl Message<'_> {
    /// The type byte.
    pub fn kind(&self) -> u8 {
        match self {
            Message::State(_) => kind::STATE,
            Message::StatusRequest => kind::STATUS_REQUEST,
            Message::Reset => kind::RESET,
            Message::UploadBegin { .. } => kind::UPLOAD_BEGIN,
            Message::UploadChunk { .. } => kind::UPLOAD_CHUNK,
            Message::UploadCommit { .. } => kind::UPLOAD_COMMIT,
            Message::Torque { .. } => kind::TORQUE,
            Message::Status(_) => kind::STATUS,
            Message::UploadAck { .. } => kind::UPLOAD_ACK,
            Message::Accepted { .. } => kind::ACCEPTED,
            Message::Error { .. } => kind::ERROR,
        }
    }

    /// Whether the host sends it (a request) rather than the controller.
    pub fn is_request(&self) -> bool {
        self.kind() < 0x80
    }
}

/// A frame: a sequence number and a message. A reply carries the sequence
/// number of the request it answers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<'a> {
    /// Sequence number.
    pub seq: u16,
    /// Type and body.
    pub msg: Message<'a>,
}

/// Why a frame could not be encoded or decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LinkError {
    /// Not a valid COBS encoding.
    Framing,
    /// Shorter than [`MIN_PAYLOAD`].
    Short,
    /// CRC mismatch.
    Crc,
    /// Another protocol version (the byte received).
    Version(u8),
    /// An unknown type byte.
    UnknownType(u8),
    /// A body of the wrong length for its type.
    Length,
    /// More bytes than [`MAX_FRAME`] before a delimiter.
    Oversized,
    /// The output buffer is too short (encoding), or a chunk longer than
    /// [`MAX_CHUNK`].
    BufferTooSmall,
}

impl LinkError {
    /// The wire error code the controller answers for this failure.
    pub fn code(self) -> ErrorCode {
        match self {
            LinkError::Framing => ErrorCode::Framing,
            LinkError::Short => ErrorCode::Short,
            LinkError::Crc => ErrorCode::Crc,
            LinkError::Version(_) => ErrorCode::Version,
            LinkError::UnknownType(_) => ErrorCode::UnknownType,
            LinkError::Length | LinkError::BufferTooSmall => ErrorCode::Length,
            LinkError::Oversized => ErrorCode::Oversized,
        }
    }
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::Version(v) => write!(f, "protocol version {v}, expected {VERSION}"),
            LinkError::UnknownType(t) => write!(f, "unknown message type {t:#04x}"),
            LinkError::BufferTooSmall => f.write_str("buffer too small"),
            e => f.write_str(e.code().describe()),
        }
    }
}

fn put_u32(out: &mut [u8], at: usize, v: u32) {
    out[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn get_u32(b: &[u8], at: usize) -> u32 {
    let mut w = [0u8; 4];
    w.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(w)
}

impl Frame<'_> {
    /// Writes the body into `b` (at least [`MAX_BODY`] long); returns its
    /// length.
    fn body(&self, b: &mut [u8; MAX_BODY]) -> Result<usize, LinkError> {
        Ok(match self.msg {
            Message::State(s) => {
                for (i, v) in s.iter().enumerate() {
                    put_u32(b, 4 * i, v.to_bits());
                }
                24
            }
            Message::StatusRequest | Message::Reset => 0,
            Message::UploadBegin { len } => {
                put_u32(b, 0, len);
                4
            }
            Message::UploadChunk { offset, data } => {
                if data.is_empty() || data.len() > MAX_CHUNK {
                    return Err(LinkError::BufferTooSmall);
                }
                put_u32(b, 0, offset);
                b[4..4 + data.len()].copy_from_slice(data);
                4 + data.len()
            }
            Message::UploadCommit { crc } => {
                put_u32(b, 0, crc);
                4
            }
            Message::Torque { tau, mode, cycles } => {
                put_u32(b, 0, tau.to_bits());
                b[4] = mode;
                put_u32(b, 5, cycles);
                9
            }
            Message::Status(s) => {
                b[0] = VERSION;
                b[1] = s.flags;
                put_u32(b, 2, s.policy_crc);
                put_u32(b, 6, s.policy_len);
                put_u32(b, 10, s.steps);
                put_u32(b, 14, s.last_cycles);
                put_u32(b, 18, s.peak_stack);
                put_u32(b, 22, s.capacity);
                26
            }
            Message::UploadAck { next } => {
                put_u32(b, 0, next);
                4
            }
            Message::Accepted { crc, len } => {
                put_u32(b, 0, crc);
                put_u32(b, 4, len);
                8
            }
            Message::Error { code, detail } => {
                b[0] = code;
                put_u32(b, 1, detail);
                5
            }
        })
    }

    /// Writes the frame for the wire into `out`: COBS of the payload, then
    /// the 0x00 delimiter. Returns the bytes written ([`MAX_FRAME`] at most).
    ///
    /// # Errors
    /// [`LinkError::BufferTooSmall`]: `out` too short, or an upload chunk
    /// empty or longer than [`MAX_CHUNK`].
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, LinkError> {
        let mut body = [0u8; MAX_BODY];
        let n = self.body(&mut body)?;
        let mut p = [0u8; MAX_PAYLOAD];
        p[0] = VERSION;
        p[1] = self.msg.kind();
        p[2..4].copy_from_slice(&self.seq.to_le_bytes());
        p[HEADER..HEADER + n].copy_from_slice(&body[..n]);
        let crc = crc32(&p[..HEADER + n]);
        put_u32(&mut p, HEADER + n, crc);
        let len = HEADER + n + TRAILER;
        let w = cobs::encode(&p[..len], out).ok_or(LinkError::BufferTooSmall)?;
        *out.get_mut(w).ok_or(LinkError::BufferTooSmall)? = 0;
        Ok(w + 1)
    }
}

/// Decodes one frame: `cobs` is what came before a delimiter (without it);
/// `scratch` (at least [`MAX_PAYLOAD`] bytes) receives the payload, which
/// an upload chunk's data borrows.
///
/// Checks, in order: COBS, length, CRC, version, type, body length.
///
/// # Errors
/// The first check that fails, as a [`LinkError`].
pub fn decode<'a>(cobs: &[u8], scratch: &'a mut [u8]) -> Result<Frame<'a>, LinkError> {
    if cobs.len() > MAX_FRAME - 1 {
        return Err(LinkError::Oversized);
    }
    let n = cobs::decode(cobs, scratch).ok_or(LinkError::Framing)?;
    let p: &'a [u8] = &scratch[..n];
    if n < MIN_PAYLOAD {
        return Err(LinkError::Short);
    }
    let body_end = n - TRAILER;
    if crc32(&p[..body_end]) != get_u32(p, body_end) {
        return Err(LinkError::Crc);
    }
    if p[0] != VERSION {
        return Err(LinkError::Version(p[0]));
    }
    let seq = u16::from_le_bytes([p[2], p[3]]);
    let b: &'a [u8] = &p[HEADER..body_end];
    let want = |len: usize| {
        if b.len() == len {
            Ok(())
        } else {
            Err(LinkError::Length)
        }
    };
    let msg = match p[1] {
        kind::STATE => {
            want(24)?;
            Message::State(core::array::from_fn(|i| f32::from_bits(get_u32(b, 4 * i))))
        }
        kind::STATUS_REQUEST => want(0).map(|_| Message::StatusRequest)?,
        kind::RESET => want(0).map(|_| Message::Reset)?,
        kind::UPLOAD_BEGIN => want(4).map(|_| Message::UploadBegin { len: get_u32(b, 0) })?,
        kind::UPLOAD_CHUNK => {
            if b.len() < 5 || b.len() > 4 + MAX_CHUNK {
                return Err(LinkError::Length);
            }
            Message::UploadChunk {
                offset: get_u32(b, 0),
                data: &b[4..],
            }
        }
        kind::UPLOAD_COMMIT => want(4).map(|_| Message::UploadCommit { crc: get_u32(b, 0) })?,
        kind::TORQUE => want(9).map(|_| Message::Torque {
            tau: f32::from_bits(get_u32(b, 0)),
            mode: b[4],
            cycles: get_u32(b, 5),
        })?,
        kind::STATUS => {
            want(26)?;
            if b[0] != VERSION {
                return Err(LinkError::Version(b[0]));
            }
            Message::Status(Status {
                flags: b[1],
                policy_crc: get_u32(b, 2),
                policy_len: get_u32(b, 6),
                steps: get_u32(b, 10),
                last_cycles: get_u32(b, 14),
                peak_stack: get_u32(b, 18),
                capacity: get_u32(b, 22),
            })
        }
        kind::UPLOAD_ACK => want(4).map(|_| Message::UploadAck {
            next: get_u32(b, 0),
        })?,
        kind::ACCEPTED => want(8).map(|_| Message::Accepted {
            crc: get_u32(b, 0),
            len: get_u32(b, 4),
        })?,
        kind::ERROR => want(5).map(|_| Message::Error {
            code: b[0],
            detail: get_u32(b, 1),
        })?,
        t => return Err(LinkError::UnknownType(t)),
    };
    Ok(Frame { seq, msg })
}

/// Collects received bytes into frames: everything up to a 0x00. `N` is
/// the capacity, at least [`MAX_FRAME`]; a longer run of bytes is reported
/// once, at its delimiter, as [`LinkError::Oversized`].
#[derive(Clone, Debug)]
pub struct Deframer<const N: usize> {
    buf: [u8; N],
    len: usize,
    overflow: bool,
}

impl<const N: usize> Default for Deframer<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Deframer<N> {
    /// An empty deframer.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            overflow: false,
        }
    }

    /// Drops any partial frame.
    pub fn clear(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Takes one byte. At a delimiter returns the frame's COBS bytes (an
    /// empty frame, two delimiters in a row, is skipped), or
    /// [`LinkError::Oversized`] for a frame longer than `N`.
    pub fn push(&mut self, byte: u8) -> Option<Result<&[u8], LinkError>> {
        if byte == 0 {
            let (len, overflow) = (self.len, self.overflow);
            self.len = 0;
            self.overflow = false;
            if overflow {
                return Some(Err(LinkError::Oversized));
            }
            if len == 0 {
                return None;
            }
            return Some(Ok(&self.buf[..len]));
        }
        match self.buf.get_mut(self.len) {
            Some(slot) => {
                *slot = byte;
                self.len += 1;
            }
            None => self.overflow = true,
        }
        None
    }
}

/// Why a request's sequence number was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SeqError {
    /// The last accepted number again (detail: the expected one).
    Repeated(u16),
    /// Neither the next nor the last (detail: the expected one).
    OutOfOrder(u16),
}

impl SeqError {
    /// The wire error code.
    pub fn code(self) -> ErrorCode {
        match self {
            SeqError::Repeated(_) => ErrorCode::Repeated,
            SeqError::OutOfOrder(_) => ErrorCode::OutOfOrder,
        }
    }

    /// The sequence number the controller expected.
    pub fn expected(self) -> u16 {
        match self {
            SeqError::Repeated(s) | SeqError::OutOfOrder(s) => s,
        }
    }
}

/// The controller's sequence rule: after a `RESET` with number `s` (or
/// any first request) the next request must carry `s + 1` (wrapping); the
/// last number again is a repeat, anything else is out of order. A refused
/// request does not move the expected number.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sequencer {
    last: Option<u16>,
}

impl Sequencer {
    /// A sequencer that accepts any first number.
    pub const fn new() -> Self {
        Self { last: None }
    }

    /// Resynchronises on a `RESET`'s number.
    pub fn reset(&mut self, seq: u16) {
        self.last = Some(seq);
    }

    /// The number of the last accepted request.
    pub fn last(&self) -> Option<u16> {
        self.last
    }

    /// Accepts `seq` if it is the next one.
    ///
    /// # Errors
    /// [`SeqError`].
    pub fn accept(&mut self, seq: u16) -> Result<(), SeqError> {
        match self.last {
            None => {
                self.last = Some(seq);
                Ok(())
            }
            Some(l) if seq == l.wrapping_add(1) => {
                self.last = Some(seq);
                Ok(())
            }
            Some(l) if seq == l => Err(SeqError::Repeated(l.wrapping_add(1))),
            Some(l) => Err(SeqError::OutOfOrder(l.wrapping_add(1))),
        }
    }
}

/// The CRC that names a policy file (in `STATUS`, `UPLOAD_COMMIT` and
/// `ACCEPTED`): CRC-32 of all its bytes but the last four, which for a
/// valid file is the checksum the file stores. (The CRC-32 of a whole
/// valid file is the same for every file, the CRC residue 0x2144DF1C.)
pub fn policy_crc(bytes: &[u8]) -> u32 {
    crc32(&bytes[..bytes.len().saturating_sub(4)])
}

/// The `detail` of a [`ErrorCode::PolicyRejected`] error: which check of
/// the policy decoder failed (see [`policy_rejection`] for the text).
pub fn policy_rejection_detail(e: &policy_runtime::DecodeError) -> u32 {
    use policy_runtime::DecodeError as D;
    match e {
        D::Truncated => 1,
        D::BadMagic => 2,
        D::UnsupportedVersion { .. } => 3,
        D::Malformed => 4,
        D::TrailingBytes { .. } => 5,
        D::BadChecksum { .. } => 6,
        D::NameTooLong => 7,
        D::InvalidArchitecture(_) => 8,
        D::WrongParamCount { .. } => 9,
        D::ArchitectureMismatch => 10,
        D::Misaligned => 11,
        D::NonFinite { .. }
        | D::InvalidScale { .. }
        | D::SubnormalParam { .. }
        | D::ParamTooLarge { .. }
        | D::MayOverflow { .. } => 12,
        D::InvalidBeta
        | D::InvalidRho
        | D::InvalidDt
        | D::InvalidSubsteps
        | D::InvalidEvaluation => 13,
        _ => 0,
    }
}

/// The text for a [`policy_rejection_detail`].
pub fn policy_rejection(detail: u32) -> &'static str {
    match detail {
        1 => "policy file is truncated",
        2 => "not a policy file (bad magic)",
        3 => "unsupported policy format version",
        4 => "malformed policy file",
        5 => "trailing bytes after the policy",
        6 => "policy file checksum mismatch",
        7 => "policy name too long",
        8 => "invalid architecture",
        9 => "wrong parameter count",
        10 => "architecture differs from the firmware's compiled sizes",
        11 => "policy parameters misaligned",
        12 => "a parameter value check failed",
        13 => "a metadata value check failed",
        _ => "policy rejected",
    }
}

#[cfg(test)]
mod tests;
