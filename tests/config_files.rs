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
fn calibration_sim_lab_config_parses_and_its_robot_is_in_the_default_lab() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{dir}/config/sim-lab-calibrate.toml")).unwrap();
    let cfg: LabConfig = toml::from_str(&text).unwrap();
    cfg.validate().unwrap();
    let plant = cfg.robots[0].plant.expect("a plant to recover");
    assert_eq!(plant.gain, [0.98, 1.02]);
    // docs/calibration.md sweeps it with config/default.toml
    let station = puzzleswarm::config::LabConfig::load(std::path::Path::new(&format!(
        "{dir}/config/default.toml"
    )))
    .unwrap();
    let r = station
        .robots
        .iter()
        .find(|r| r.name == cfg.robots[0].name)
        .unwrap();
    assert_eq!(r.address, cfg.robots[0].address);
    assert!(station.safety.arena.is_some(), "a sweep needs the arena");
}

#[test]
fn example_poses_parse() {
    let path = format!("{}/config/example-poses.json", env!("CARGO_MANIFEST_DIR"));
    let robots = puzzleswarm::dryrun::parse_poses(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert_eq!(robots.len(), 4);
}

#[test]
fn default_lab_config_validates() {
    let path = std::path::PathBuf::from(format!(
        "{}/config/default.toml",
        env!("CARGO_MANIFEST_DIR")
    ));
    let cfg = puzzleswarm::config::LabConfig::load(&path).unwrap();
    assert_eq!(cfg.robots.len(), 4);
    assert!(cfg.warnings().is_empty(), "the demo lab sets an allow-list");
    // the demo lab's robots are the sim lab's robots
    let lab: LabConfig = toml::from_str(
        &std::fs::read_to_string(format!(
            "{}/config/sim-lab.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap(),
    )
    .unwrap();
    for (a, b) in cfg.robots.iter().zip(&lab.robots) {
        assert_eq!((&a.name, a.kind, a.address), (&b.name, b.kind, b.address));
    }
}

#[test]
fn check_config_prints_the_effective_configuration() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args([
            "check-config",
            &format!("{}/config/default.toml", env!("CARGO_MANIFEST_DIR")),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    // every default is filled in, e.g. a control key the file leaves out
    assert!(text.contains("graze_gap"));
    let back = puzzleswarm::config::LabConfig::from_toml(&text).unwrap();
    back.validate().unwrap();

    let bad = std::env::temp_dir().join(format!("puzzleswarm-bad-{}.toml", std::process::id()));
    std::fs::write(&bad, "[goal]\nshape = \"line:2\"\n[[robot]]\nname = \"p11\"\nkind = \"pilot\"\naddress = \"127.0.0.11:47000\"\n").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args(["check-config", bad.to_str().unwrap()])
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&bad);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("goal.shape: `line:2` has 2 slots but 1 robots"));
}

#[test]
fn the_documented_example_mission_validates() {
    let doc = std::fs::read_to_string(format!(
        "{}/docs/configuration.md",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let start = doc
        .find("```toml\n[mission]")
        .expect("the example is in the docs")
        + 8;
    let len = doc[start..].find("```").unwrap();
    let mut table: toml::Table = toml::from_str(&doc[start..start + len]).unwrap();
    let mission: puzzleswarm::mission::MissionConfig =
        table.remove("mission").unwrap().try_into().unwrap();
    assert_eq!(mission.stages.len(), 5);
    let names: Vec<String> = (11..15).map(|k| format!("p{k}")).collect();
    mission
        .validate(&puzzleswarm::control::ControlParams::default(), &names)
        .unwrap();
    // and the demo lab's file runs the demo's mission
    let cfg = puzzleswarm::config::LabConfig::load(std::path::Path::new(&format!(
        "{}/config/default.toml",
        env!("CARGO_MANIFEST_DIR")
    )))
    .unwrap();
    assert_eq!(cfg.mission, puzzleswarm::demo::fig6_mission());
}

#[test]
fn a_mistake_in_the_file_prints_its_cause_not_a_backtrace() {
    let bad = std::env::temp_dir().join(format!("puzzleswarm-key-{}.toml", std::process::id()));
    std::fs::write(&bad, "[nonsense]\nx = 1\n").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args(["check-config", bad.to_str().unwrap()])
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&bad);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(stderr.contains("unknown field `nonsense`"), "{stderr}");
    assert!(!stderr.to_lowercase().contains("backtrace"), "{stderr}");
}

#[test]
fn a_command_line_mistake_exits_2() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args(["demo", "--time-limit", "0s"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--time-limit"));
}
