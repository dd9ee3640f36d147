//! `duqim-perception`: camera frames in, scene estimates out.
//!
//! - [`adjnet`]: Adj-Net through ONNX Runtime (`ort`, library loaded from the
//!   PyPI wheel by [`runtime`]): contract checks, preprocessing, decoding.
//! - [`oracle`]: the labelled ground-truth backend with configurable noise.
//! - [`grasp_net`]: the GR-ConvNet-style grasp network and grasps from its maps.
//! - [`grasp`]: analytic top-down grasps from depth, and the hand-fit check both use.
//! - [`serve`]: the iceoryx2 process loop.
//! - [`metrics`], [`dataset`], [`eval`]: VMRN metrics on a VMRD-layout data set;
//!   [`grasp_eval`]: the rectangle metric of the grasp network.

pub mod adjnet;
pub mod dataset;
pub mod error;
pub mod eval;
pub mod frame;
pub mod grasp;
pub mod grasp_eval;
pub mod grasp_net;
pub mod metrics;
pub mod oracle;
pub mod runtime;
pub mod serve;

pub use error::{PerceptionError, Result};
