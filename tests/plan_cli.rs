//! `puzzleswarm plan`: the dry run as a lab engineer calls it.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
}

fn example_poses() -> String {
    format!("{}/config/example-poses.json", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn json_output_has_the_documented_shape() {
    let out = bin()
        .args([
            "plan",
            "--goal",
            "mesh:2,2",
            "--poses",
            &example_poses(),
            "--pin-pilots",
            "front",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let assignment = v["assignment"].as_array().unwrap();
    let pairs = v["pairs"].as_array().unwrap();
    assert_eq!(assignment.len(), 4);
    assert_eq!(pairs.len(), 3);
    // the pilot (p11) is pinned to the front slot: mesh:2,2's slot 2 at x = L/2
    let p11 = assignment.iter().find(|a| a["robot"] == "p11").unwrap();
    assert_eq!(p11["slot"], 2);
    // slots are a permutation
    let mut slots: Vec<u64> = assignment
        .iter()
        .map(|a| a["slot"].as_u64().unwrap())
        .collect();
    slots.sort();
    assert_eq!(slots, vec![0, 1, 2, 3]);
    // goal poses are centre-aligned with the robots (Eq. 9)
    let robots: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(example_poses()).unwrap()).unwrap();
    let mean = |xs: Vec<f64>| xs.iter().sum::<f64>() / xs.len() as f64;
    for axis in 0..2 {
        let goal = mean(
            assignment
                .iter()
                .map(|a| a["goal"][axis].as_f64().unwrap())
                .collect(),
        );
        let real = mean(
            robots
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r["pose"][axis].as_f64().unwrap())
                .collect(),
        );
        assert!((goal - real).abs() < 1e-12);
    }
    // execution order: non-decreasing goal distance, column pairs (L) before the mesh pair (√1.25·L)
    let d: Vec<f64> = pairs
        .iter()
        .map(|p| p["goal_distance"].as_f64().unwrap())
        .collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1] + 1e-12));
    assert!((d[0] - 0.05).abs() < 1e-9 && (d[2] - 0.05 * 1.25f64.sqrt()).abs() < 1e-9);
    for p in pairs {
        assert_eq!(p["robots"].as_array().unwrap().len(), 2);
        for pt in p["points"].as_array().unwrap() {
            for c in pt.as_array().unwrap() {
                assert!(c.as_f64().unwrap().abs() <= 0.025 + 1e-12);
            }
        }
    }
}

#[test]
fn table_output_and_clear_errors() {
    let out = bin()
        .args(["plan", "--goal", "line:4", "--poses", &example_poses()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("assignment") && text.contains("pairs, in execution order"));
    assert_eq!(text.matches("goal distance").count(), 3);

    let bad = bin()
        .args(["plan", "--goal", "line:5", "--poses", &example_poses()])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("5 slot(s) but there are 4 robot(s)"));

    let pins = bin()
        .args([
            "plan",
            "--goal",
            "line:4",
            "--poses",
            &example_poses(),
            "--pin-pilots",
            "front,back",
        ])
        .output()
        .unwrap();
    assert!(!pins.status.success());
    assert!(String::from_utf8_lossy(&pins.stderr).contains("roster has 1"));

    let missing = bin()
        .args([
            "plan",
            "--goal",
            "line:4",
            "--poses",
            "/nonexistent/poses.json",
        ])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("cannot read poses file"));
}
