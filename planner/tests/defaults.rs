//! `config/launch.conf` states the same defaults as the libraries the
//! processes take them from, so a value changed in one place cannot silently
//! differ between `scripts/launch.sh` and a process started by hand.

use std::collections::HashMap;

use duqim_perception::adjnet::{NMS_IOU, OBJECT_THRESHOLD};
use duqim_planner::decision::DecisionConfig;
use duqim_planner::episode::EpisodeConfig;

fn launch_conf() -> HashMap<String, String> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/launch.conf");
    let text = std::fs::read_to_string(path).expect("config/launch.conf is readable");
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.trim().to_owned(), v.trim().trim_matches('"').to_owned()))
        .collect()
}

fn number(conf: &HashMap<String, String>, key: &str) -> f64 {
    conf.get(key)
        .unwrap_or_else(|| panic!("config/launch.conf has no {key}"))
        .parse()
        .unwrap_or_else(|e| panic!("config/launch.conf {key}: {e}"))
}

#[test]
fn the_launcher_config_states_the_libraries_defaults() {
    let conf = launch_conf();
    let decision = DecisionConfig::default();
    let episode = EpisodeConfig::default();
    let close = |key: &str, want: f64| {
        let got = number(&conf, key);
        assert!(
            (got - want).abs() < 1e-6,
            "config/launch.conf {key}={got}, the library's default is {want}"
        );
    };
    close("H_TH", f64::from(decision.h_th));
    close("SAFE_THRESHOLD", f64::from(decision.safe_threshold));
    close("MAX_VIEWS", decision.max_views as f64);
    close("PUSH_BELOW", f64::from(decision.push_below));
    close("MAX_ACTIONS", episode.max_actions as f64);
    close("REPLY_TIMEOUT", episode.timeout.as_secs_f64());
    close("OBJECT_THRESHOLD", f64::from(OBJECT_THRESHOLD));
    close("OBJECT_NMS", f64::from(NMS_IOU));
}

#[test]
fn the_launcher_gives_every_process_the_standard_cells_description() {
    let conf = launch_conf();
    let file = conf
        .get("WORKCELL")
        .expect("config/launch.conf has WORKCELL");
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(file);
    let cell = duqim_shared::workcell::Workcell::load(&path).expect("WORKCELL loads");
    assert_eq!(
        cell,
        EpisodeConfig::default().cell,
        "{file} and the planner's default cell differ"
    );
}
