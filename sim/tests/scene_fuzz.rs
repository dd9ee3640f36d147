//! The scene-file parser and the scene builder meet arbitrary input without
//! panicking: malformed text is a `SceneFormat` error, absurd numbers (NaN,
//! ±∞, huge, negative; TOML can spell all of them) an `ImpossibleScene`, and a
//! scene they accept builds a world or says why not.

use duqim_sim::error::SimError;
use duqim_sim::scene::SceneFile;
use duqim_sim::world::World;
use proptest::prelude::*;
use proptest::strategy::ValueTree;

/// A float as TOML writes it, absurd ones included.
fn toml_float() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (-1.0f64..1.0).prop_map(|v| format!("{v:.4}")),
        1 => Just("nan".to_string()),
        1 => Just("inf".to_string()),
        1 => Just("-inf".to_string()),
        1 => Just("1e30".to_string()),
        1 => Just("-0.0".to_string()),
        1 => Just("0.0".to_string()),
    ]
}

/// A value in `range` three times in four, else any TOML float.
fn sometimes_absurd(range: core::ops::Range<f64>) -> impl Strategy<Value = String> {
    prop_oneof![
        3 => range.prop_map(|v| format!("{v:.4}")),
        1 => toml_float(),
    ]
}

fn vec3() -> impl Strategy<Value = String> {
    proptest::collection::vec(toml_float(), 3).prop_map(|v| format!("[{}]", v.join(", ")))
}

/// A position mostly inside the bin (so that worlds get built), sometimes absurd.
fn position() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (0.35f64..0.65, -0.2f64..0.2, 0.0f64..0.2)
            .prop_map(|(x, y, z)| format!("[{x:.4}, {y:.4}, {z:.4}]")),
        1 => vec3(),
    ]
}

/// Half extents mostly of graspable size, sometimes absurd.
fn half_extents() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => proptest::collection::vec(0.003f64..0.08, 3)
            .prop_map(|v| format!("[{:.4}, {:.4}, {:.4}]", v[0], v[1], v[2])),
        1 => vec3(),
    ]
}

/// One `[[objects]]` table, each key present or not, values in and out of range.
fn object() -> impl Strategy<Value = String> {
    (
        prop_oneof![
            4 => Just("box"),
            4 => Just("cylinder"),
            4 => Just("plate"),
            4 => Just("tube"),
            1 => Just("cone"),
        ],
        half_extents(),
        position(),
        proptest::option::of(vec3()),
        proptest::option::of(sometimes_absurd(0.01..2.0)),
        proptest::option::of(sometimes_absurd(0.0..2.0)),
        any::<bool>(),
    )
        .prop_map(|(shape, half, pos, rpy, mass, friction, fragile)| {
            let mut t = format!(
                "[[objects]]\nshape = \"{shape}\"\nhalf_extents = {half}\nposition = {pos}\nfragile = {fragile}\n"
            );
            if let Some(r) = rpy {
                t += &format!("rpy = {r}\n");
            }
            if let Some(m) = mass {
                t += &format!("mass = {m}\n");
            }
            if let Some(f) = friction {
                t += &format!("friction = {f}\n");
            }
            t
        })
}

/// A generated scene's header with counts and seeds in and out of range.
fn generated() -> impl Strategy<Value = String> {
    (
        prop_oneof![
            Just("orderly"),
            Just("random"),
            Just("hierarchy"),
            Just("spiral")
        ],
        any::<u64>(),
        proptest::option::of(0usize..40),
        proptest::option::of(0usize..40),
    )
        .prop_map(|(family, seed, lo, hi)| {
            let mut t = format!("family = \"{family}\"\nseed = {seed}\n");
            if let Some(lo) = lo {
                t += &format!("min_objects = {lo}\n");
            }
            if let Some(hi) = hi {
                t += &format!("max_objects = {hi}\n");
            }
            t
        })
}

/// Parses and builds `text` (and its world, with `world`); every failure
/// must be one of the scene errors.
fn load(text: &str, world: bool) {
    let file = match SceneFile::parse(text, "fuzz.toml") {
        Ok(f) => f,
        Err(e) => {
            assert!(matches!(e, SimError::SceneFormat { .. }), "{e:?}");
            return;
        }
    };
    match file.build() {
        // What the builder accepts, the world either takes or refuses.
        Ok(scene) if world => {
            if let Err(e) = World::new(&scene) {
                assert!(matches!(e, SimError::ImpossibleScene(_)), "{e:?}");
            }
        }
        Ok(_) => {}
        Err(e) => assert!(matches!(e, SimError::ImpossibleScene(_)), "{e:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn hand_placed_scenes_with_absurd_numbers_never_panic(
        objects in proptest::collection::vec(object(), 0..5),
    ) {
        load(&objects.concat(), true);
    }

    /// Enough cases reach the world (overlap and settling checks) to mean
    /// something: counted over a fixed sample, not assumed.
    #[test]
    fn some_fuzzed_scenes_reach_the_world(_x in 0..1u8) {
        let mut runner = proptest::test_runner::TestRunner::deterministic();
        let strategy = proptest::collection::vec(object(), 1..4);
        let (mut built, mut worlds) = (0, 0);
        for _ in 0..64 {
            let text = strategy.new_tree(&mut runner).unwrap().current().concat();
            if let Ok(scene) = SceneFile::parse(&text, "fuzz.toml").and_then(|f| f.build()) {
                built += 1;
                worlds += usize::from(World::new(&scene).is_ok());
            }
        }
        prop_assert!(built >= 4 && worlds >= 2, "{built} scenes built, {worlds} worlds");
    }

    #[test]
    fn generated_scene_headers_never_panic(header in generated()) {
        // Generating checks the counts; dropping a pile to rest takes
        // seconds a case, and the generator's own tests cover it.
        load(&header, false);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Arbitrary text, and valid text with bytes cut or changed.
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        if let Err(e) = SceneFile::parse(&text, "fuzz.toml") {
            prop_assert!(matches!(e, SimError::SceneFormat { .. }), "{:?}", e);
        }
    }

    #[test]
    fn a_damaged_valid_file_never_panics(cut in 0usize..400, at in 0usize..400, byte in 0x20u8..0x7f) {
        let good = include_str!("../../planner/tests/stack.toml");
        let mut b: Vec<u8> = good.as_bytes().to_vec();
        let at = at.min(b.len() - 1);
        b[at] = byte;
        b.truncate(b.len().saturating_sub(cut));
        // Parsing and building are cheap; the world is left to the cases above.
        if let Ok(text) = String::from_utf8(b)
            && let Ok(file) = SceneFile::parse(&text, "fuzz.toml")
        {
            let _ = file.build();
        }
    }
}
