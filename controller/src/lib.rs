//! `duqim-controller`: the 1 kHz joint impedance controller.
//!
//! Not built yet (issue 4): this crate is a workspace member so that the
//! workspace layout is fixed from the start.
