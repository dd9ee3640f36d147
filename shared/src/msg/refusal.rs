//! Perception → planner: a frame perception could not use, and why.
//!
//! Without it a frame the models cannot take (a camera at another resolution,
//! a non-finite output) looks to the planner like a silent perception process,
//! and the planner can only time out asking whether perception runs. With it
//! the planner names the cause at once.

use iceoryx2::prelude::ZeroCopySend;

use super::assert_layout;

/// Longest reason carried, in bytes (UTF-8, cut at a character boundary).
pub const MAX_REASON_BYTES: usize = 240;

/// `duqim/v1/perception/refusal`: frame `frame_seq` (taken at
/// `frame_stamp_ns`) gave no estimate.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("duqim::v1::FrameRefusal")]
pub struct FrameRefusal {
    /// The refused frame's sequence number.
    pub frame_seq: u64,
    /// The refused frame's capture stamp (ns, monotonic), as in its header.
    pub frame_stamp_ns: u64,
    /// Valid bytes in `reason`.
    pub reason_len: u32,
    /// Reserved, zero.
    pub _pad: u32,
    /// Why, UTF-8.
    pub reason: [u8; MAX_REASON_BYTES],
}
assert_layout!(FrameRefusal, size = 264, align = 8);

impl FrameRefusal {
    /// A refusal of the frame `(frame_seq, frame_stamp_ns)`; a longer reason
    /// is cut at the last character boundary that fits.
    pub fn new(frame_seq: u64, frame_stamp_ns: u64, why: &str) -> Self {
        let mut n = why.len().min(MAX_REASON_BYTES);
        while !why.is_char_boundary(n) {
            n -= 1;
        }
        let mut reason = [0u8; MAX_REASON_BYTES];
        reason[..n].copy_from_slice(&why.as_bytes()[..n]);
        Self {
            frame_seq,
            frame_stamp_ns,
            reason_len: n as u32,
            _pad: 0,
            reason,
        }
    }

    /// The reason; a corrupt length or invalid UTF-8 from a foreign sender
    /// reads as much as is valid, never panics.
    pub fn reason(&self) -> &str {
        let n = (self.reason_len as usize).min(MAX_REASON_BYTES);
        match core::str::from_utf8(&self.reason[..n]) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&self.reason[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reason_round_trips_and_a_long_one_is_cut_on_a_character() {
        let r = FrameRefusal::new(3, 7, "image 640×480");
        assert_eq!((r.frame_seq, r.frame_stamp_ns), (3, 7));
        assert_eq!(r.reason(), "image 640×480");
        let long = "×".repeat(200); // 400 bytes, 2 per character
        let r = FrameRefusal::new(1, 1, &long);
        assert_eq!(r.reason(), "×".repeat(MAX_REASON_BYTES / 2));
    }

    #[test]
    fn a_corrupt_refusal_reads_without_panicking() {
        let mut r = FrameRefusal::new(1, 1, "ok");
        r.reason_len = u32::MAX;
        assert!(r.reason().starts_with("ok"));
        r.reason[0] = 0xff;
        assert_eq!(r.reason(), "");
    }
}
