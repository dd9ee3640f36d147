//! `duqim-perception`: camera frames in, scene estimates out.
//!
//! - [`adjnet`]: Adj-Net through ONNX Runtime (`ort`, library loaded from the
//!   PyPI wheel by [`runtime`]): contract checks, preprocessing, decoding.
//! - [`oracle`]: the labelled ground-truth backend with configurable noise.
//! - [`grasp_net`]: the GR-ConvNet-style grasp network and grasps from its maps.
//! - [`grasp`]: the height map, the hand-fit check both grasp detectors use, and
//!   analytic top-down grasps from depth.
//! - [`position`]: a base-frame point for each detected object.
//! - [`serve`]: the iceoryx2 process loop.
//! - [`eval`]: VMRN metrics on a VMRD-layout data set, and the grasp network's
//!   rectangle metric.

pub mod adjnet;
pub mod error;
pub mod eval;
pub mod frame;
pub mod grasp;
pub mod grasp_net;
pub mod oracle;
pub mod position;
pub mod runtime;
pub mod serve;

pub use error::{PerceptionError, Result};
