//! Boundary checks: NaN/Inf and range rejection, shared by every process.

use crate::error::{Error, Result};
use crate::msg::{MAX_IMAGE_HEIGHT, MAX_IMAGE_WIDTH};

/// Rejects NaN and infinities.
pub fn finite(what: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::NonFinite { what, value })
    }
}

/// Rejects any non-finite element.
pub fn all_finite(what: &'static str, values: &[f64]) -> Result<()> {
    values.iter().try_for_each(|&v| finite(what, v).map(|_| ()))
}

/// Rejects any non-finite element of an `f32` slice.
pub fn all_finite_f32(what: &'static str, values: &[f32]) -> Result<()> {
    values
        .iter()
        .try_for_each(|&v| finite(what, f64::from(v)).map(|_| ()))
}

/// Rejects values that are non-finite or outside `[min, max]`.
pub fn in_range(what: &'static str, value: f64, min: f64, max: f64) -> Result<f64> {
    finite(what, value)?;
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(Error::OutOfRange {
            what,
            value,
            min,
            max,
        })
    }
}

/// The longest wait or run any option may ask for: one day (s). A larger
/// value is a typo, and `Duration::from_secs_f64` panics on absurd ones.
pub const MAX_SECONDS: f64 = 86_400.0;

/// A positive, finite number of seconds up to [`MAX_SECONDS`], as a `Duration`.
pub fn seconds(what: &'static str, value: f64) -> Result<core::time::Duration> {
    in_range(what, value, 0.0, MAX_SECONDS)?;
    if value <= 0.0 {
        return Err(Error::OutOfRange {
            what,
            value,
            min: f64::MIN_POSITIVE,
            max: MAX_SECONDS,
        });
    }
    Ok(core::time::Duration::from_secs_f64(value))
}

/// A count in `[min, max]` (threads, frames), checked before it is used.
pub fn count(what: &'static str, value: u64, min: u64, max: u64) -> Result<u64> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(Error::OutOfRange {
            what,
            value: value as f64,
            min: min as f64,
            max: max as f64,
        })
    }
}

/// Rejects values that are not probabilities (NaN, Inf, or outside [0, 1]).
pub fn probability(what: &'static str, value: f32) -> Result<f32> {
    let v = f64::from(value);
    finite(what, v)?;
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(Error::NotAProbability { what, value: v })
    }
}

/// Rejects an image size with a side of zero or above the shared maximum;
/// `what` names the width and the height for the error.
pub fn image_size(what: [&'static str; 2], width: u32, height: u32) -> Result<()> {
    for (what, side, max) in [
        (what[0], width, MAX_IMAGE_WIDTH),
        (what[1], height, MAX_IMAGE_HEIGHT),
    ] {
        if side == 0 || side > max {
            return Err(Error::OutOfRange {
                what,
                value: f64::from(side),
                min: 1.0,
                max: f64::from(max),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_seconds_and_counts_are_refused_not_panicked_on() {
        for bad in [0.0, -1.0, 1e20, f64::NAN, f64::INFINITY, MAX_SECONDS * 1.01] {
            assert!(seconds("--timeout", bad).is_err(), "{bad}");
        }
        assert_eq!(seconds("--timeout", 2.5).unwrap().as_millis(), 2500);
        assert_eq!(seconds("--timeout", MAX_SECONDS).unwrap().as_secs(), 86_400);
        assert!(count("--threads", 0, 1, 64).is_err());
        assert!(count("--threads", 1000, 1, 64).is_err());
        assert!(count("--seconds", u64::MAX, 1, 86_400).is_err());
        assert_eq!(count("--threads", 2, 1, 64).unwrap(), 2);
        let msg = seconds("--timeout", 1e20).unwrap_err().to_string();
        assert!(msg.contains("--timeout") && msg.contains("86400"), "{msg}");
    }

    #[test]
    fn rejects_nan_inf_and_out_of_range() {
        assert!(matches!(
            finite("x", f64::NAN),
            Err(Error::NonFinite { .. })
        ));
        assert!(matches!(
            finite("x", f64::NEG_INFINITY),
            Err(Error::NonFinite { .. })
        ));
        assert!(all_finite("q", &[0.0, 1.0, f64::INFINITY]).is_err());
        assert!(all_finite_f32("a", &[0.0, f32::NAN]).is_err());
        assert!(in_range("w", 0.09, 0.0, 0.08).is_err());
        assert!(probability("A", 1.0001).is_err());
        assert!(probability("A", -0.0).is_ok());
        let msg = probability("A[0,1]", 2.0).unwrap_err().to_string();
        assert!(msg.contains("A[0,1]") && msg.contains("[0, 1]"), "{msg}");
    }
}
