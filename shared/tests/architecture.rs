//! ARCHITECTURE.md stays true: its service table lists exactly the services of
//! `duqim_shared::services::ALL` with their payloads, and the process crates
//! import no other project crate than `duqim-shared`.

use duqim_shared::services::{ALL, EVENTS};

const DOC: &str = include_str!("../../ARCHITECTURE.md");

/// The `[dependencies]` section of a workspace member's manifest.
fn dependencies(krate: &str) -> String {
    let path = format!("{}/../{krate}/Cargo.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let deps = text
        .split("[dependencies]")
        .nth(1)
        .unwrap_or_else(|| panic!("{path} has no [dependencies]"));
    deps.split("\n[").next().unwrap_or("").to_string()
}

#[test]
fn the_service_table_lists_every_service_and_its_payload() {
    let rows: Vec<&str> = DOC.lines().filter(|l| l.starts_with("| `duqim/")).collect();
    for spec in ALL {
        let row = rows
            .iter()
            .find(|r| r.starts_with(&format!("| `{}` |", spec.name)))
            .unwrap_or_else(|| panic!("ARCHITECTURE.md has no row for {}", spec.name));
        assert!(
            row.contains(&format!("| `{}` |", spec.payload)),
            "ARCHITECTURE.md: {} should carry `{}`: {row}",
            spec.name,
            spec.payload
        );
    }
    for spec in EVENTS {
        let row = rows
            .iter()
            .find(|r| r.starts_with(&format!("| `{}` |", spec.name)))
            .unwrap_or_else(|| panic!("ARCHITECTURE.md has no row for the event {}", spec.name));
        assert!(row.contains("| event |"), "{}: {row}", spec.name);
    }
    assert_eq!(
        rows.len(),
        ALL.len() + EVENTS.len(),
        "rows for services that do not exist: {rows:#?}"
    );
}

#[test]
fn process_crates_import_only_the_shared_crate() {
    let crates = ["sim", "controller", "planner", "perception", "recorder"];
    for krate in crates {
        let deps = dependencies(krate);
        for other in crates {
            let name = format!("duqim-{other}");
            assert!(
                !deps.lines().any(|l| l.trim_start().starts_with(&name)),
                "{krate} imports {name}: process crates talk only through duqim-shared's services"
            );
        }
        assert!(
            deps.contains("duqim-shared"),
            "{krate} should use duqim-shared"
        );
    }
    assert!(
        !dependencies("shared").contains("duqim-"),
        "duqim-shared imports no project crate"
    );
    // The rerun crate (hundreds of crates, a quarter of an hour to build)
    // belongs to the recorder alone.
    for krate in ["shared", "sim", "controller", "planner", "perception"] {
        assert!(
            !dependencies(krate)
                .lines()
                .any(|l| l.trim_start().starts_with("rerun")),
            "{krate} depends on rerun: only the recorder may"
        );
    }
}
