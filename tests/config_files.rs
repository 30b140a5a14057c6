//! The configuration files shipped in `config/` parse and validate, so the
//! documentation that points at them stays true.

use puzzleswarm::sim::lab::LabConfig;

#[test]
fn sim_lab_config_parses_and_validates() {
    let path = format!("{}/config/sim-lab.toml", env!("CARGO_MANIFEST_DIR"));
    let cfg: LabConfig = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    cfg.validate().unwrap();
    assert_eq!(cfg.robots.len(), 4);
    assert!(cfg.robots.iter().all(|r| r.address.ip().is_loopback()));
    // unknown keys are errors
    assert!(toml::from_str::<LabConfig>("mocap_to = \"127.0.0.1:1\"\nrobots = []\n").is_err());
}

#[test]
fn example_poses_parse() {
    let path = format!("{}/config/example-poses.json", env!("CARGO_MANIFEST_DIR"));
    let robots = puzzleswarm::dryrun::parse_poses(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert_eq!(robots.len(), 4);
}
