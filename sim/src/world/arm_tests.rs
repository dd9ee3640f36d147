use super::*;
use duqim_shared::panda::{self, READY};

fn arm_world() -> World {
    let scene = crate::scene::Scene {
        family: "empty".into(),
        seed: 0,
        objects: Vec::new(),
        settle: false,
    };
    let mut w = World::new(&scene).unwrap();
    w.add_arm(&PandaModel::default(), &READY).unwrap();
    w
}

#[test]
fn joint_angles_start_where_they_were_set() {
    let w = arm_world();
    let (q, dq) = w.arm_state().unwrap();
    for i in 0..JOINTS {
        assert!(
            (q[i] - READY[i]).abs() < 1e-5,
            "joint {i}: {} vs {}",
            q[i],
            READY[i]
        );
        assert!(dq[i].abs() < 1e-9);
    }
}

#[test]
fn gravity_compensation_from_the_shared_model_holds_the_arm_still() {
    let mut w = arm_world();
    let model = PandaModel::default();
    for _ in 0..2000 {
        let (q, _) = w.arm_state().unwrap();
        w.set_torques(&model.gravity(&q)).unwrap();
        w.step().unwrap();
    }
    let (q, _) = w.arm_state().unwrap();
    let drift = (0..JOINTS)
        .map(|i| (q[i] - READY[i]).abs())
        .fold(0.0, f64::max);
    assert!(drift < 1e-3, "drift {drift} rad after 2 s");
    // Without compensation it falls.
    w.set_torques(&[0.0; JOINTS]).unwrap();
    for _ in 0..200 {
        w.step().unwrap();
    }
    let (q2, _) = w.arm_state().unwrap();
    assert!(
        (q2[1] - q[1]).abs() > 0.01,
        "the arm must sag without gravity torques"
    );
}

#[test]
fn a_torque_step_gives_the_acceleration_the_model_predicts() {
    let mut w = arm_world();
    let model = PandaModel::default();
    let g = model.gravity(&READY);
    for joint in [0usize, 3, 5] {
        let mut w2 = arm_world();
        let step = if joint < 4 { 2.0 } else { 0.3 };
        let mut tau = g;
        tau[joint] += step;
        w2.set_torques(&tau).unwrap();
        let steps = 5;
        for _ in 0..steps {
            w2.step().unwrap();
        }
        let (_, dq) = w2.arm_state().unwrap();
        let measured = dq[joint] / (steps as f64 * 1e-3);
        // Predicted: (M + armature) q̈ = Δτ, solved by Gaussian elimination.
        let mut m = model.mass_matrix(&READY);
        for i in 0..JOINTS {
            m[i][i] += f64::from(ARMATURE);
        }
        let mut rhs = [0.0; JOINTS];
        rhs[joint] = step;
        let ddq = solve(m, rhs);
        let rel = (measured - ddq[joint]).abs() / ddq[joint].abs();
        assert!(
            rel < 0.1,
            "joint {joint}: measured {measured}, predicted {}",
            ddq[joint]
        );
    }
    w.step().unwrap();
    let _ = panda::READY;
}

fn solve(mut a: [[f64; JOINTS]; JOINTS], mut b: [f64; JOINTS]) -> [f64; JOINTS] {
    for c in 0..JOINTS {
        let p = (c..JOINTS)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap();
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..JOINTS {
            let f = a[r][c] / a[c][c];
            for k in c..JOINTS {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; JOINTS];
    for r in (0..JOINTS).rev() {
        let s: f64 = (r + 1..JOINTS).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x
}

#[test]
fn nan_torques_are_rejected() {
    let mut w = arm_world();
    let mut tau = [0.0; JOINTS];
    tau[2] = f64::NAN;
    assert!(w.set_torques(&tau).is_err());
    let mut bad = READY;
    bad[3] = 0.5;
    let scene = crate::scene::Scene {
        family: "empty".into(),
        seed: 0,
        objects: Vec::new(),
        settle: false,
    };
    let mut w2 = World::new(&scene).unwrap();
    assert!(w2.add_arm(&PandaModel::default(), &bad).is_err());
}
