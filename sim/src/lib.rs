//! `duqim-sim`: the rapier3d stand-in for the Panda, its bins and its camera.
//!
//! Not built yet (issue 3): this crate is a workspace member so that the
//! workspace layout is fixed from the start.
