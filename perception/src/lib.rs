//! `duqim-perception`: Adj-Net through ONNX Runtime, and the labelled oracle.
//!
//! Not built yet (issue 5): this crate is a workspace member so that the
//! workspace layout is fixed from the start.
