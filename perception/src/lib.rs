//! `duqim-perception`: camera frames in, scene estimates out.
//!
//! - [`adjnet`]: Adj-Net through ONNX Runtime (`ort`, library loaded from the
//!   PyPI wheel by [`runtime`]): contract checks, preprocessing, decoding.
//! - [`oracle`]: the labelled ground-truth backend with configurable noise.
//! - [`grasp`]: analytic top-down grasps from depth (until a learned map exists).
//! - [`serve`]: the iceoryx2 process loop.
//! - [`metrics`], [`dataset`], [`eval`]: VMRN metrics on a VMRD-layout data set.

pub mod adjnet;
pub mod dataset;
pub mod error;
pub mod eval;
pub mod frame;
pub mod grasp;
pub mod metrics;
pub mod oracle;
pub mod runtime;
pub mod serve;

pub use error::{PerceptionError, Result};
