//! Driving the simulated arm without the controller process, for the
//! simulator's tests and the probes in `examples/`: a joint impedance law,
//! stepping the world under it, and the top-down TCP pose they aim at.

use duqim_shared::panda::{Joints, PandaModel};

use crate::error::{Result, SimError};
use crate::world::World;

/// Joint impedance with gravity compensation at Franka's default gains:
/// the torques that pull the arm at `q`, moving at `dq`, towards `qd`.
pub fn joint_impedance(model: &PandaModel, q: &Joints, dq: &Joints, qd: &Joints) -> Joints {
    const K: Joints = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0];
    const D: Joints = [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0];
    let g = model.gravity(q);
    core::array::from_fn(|i| g[i] + K[i] * (qd[i] - q[i]) - D[i] * dq[i])
}

/// Steps `world` `ms` times (1 ms each) with the arm pulled towards `qd` by
/// [`joint_impedance`]; a world without an arm is a set-up error.
pub fn hold(world: &mut World, model: &PandaModel, qd: &Joints, ms: usize) -> Result<()> {
    for _ in 0..ms {
        let (q, dq) = world.arm_state().ok_or_else(|| {
            SimError::Config("the probe's world has no arm: call add_arm first".into())
        })?;
        world.set_torques(&joint_impedance(model, &q, &dq, qd))?;
        world.step()?;
    }
    Ok(())
}

/// The TCP at `(x, y, z)` pointing down, fingers closing along base y.
pub fn top_down(x: f64, y: f64, z: f64) -> glam::DAffine3 {
    glam::DAffine3 {
        matrix3: glam::DMat3::from_diagonal(glam::DVec3::new(1.0, -1.0, -1.0)),
        translation: glam::DVec3::new(x, y, z),
    }
}
