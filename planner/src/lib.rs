//! `duqim-planner`: DUQIM-Net's action selection (Algorithm 1) and grasp execution.
//!
//! Not built yet (issue 6): this crate is a workspace member so that the
//! workspace layout is fixed from the start.
