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
