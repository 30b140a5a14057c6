//! `puzzleswarm render`: the committed recordings draw as well-formed SVG
//! and HTML, with one trajectory per robot and one marker per connected
//! pair of the final assembly.

use puzzleswarm::record::Recording;
use puzzleswarm::report::{self, draw, RunData};
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// Checks an SVG document: well-formed, one polyline in each robot's colour
/// (its trajectory), one pair marker per connected pair.
fn check_svg(svg: &str, d: &RunData) {
    let doc = roxmltree::Document::parse(svg).expect("well-formed SVG");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    for k in 0..d.names.len() {
        let colour = hex(draw::robot_colour(k));
        let lines = doc
            .descendants()
            .filter(|n| {
                n.has_tag_name("polyline") && n.attribute("stroke") == Some(colour.as_str())
            })
            .count();
        assert_eq!(
            lines, 1,
            "robot {} ({colour}): {lines} trajectories",
            d.names[k]
        );
    }
    let marker = hex(draw::PAIR_MARKER);
    let markers = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle") && n.attribute("fill") == Some(marker.as_str()))
        .count();
    let connected = d.pairs.iter().filter(|p| p.connected_at_end).count();
    assert_eq!(markers, connected);
    // every robot, pair and stage is named somewhere in the picture
    let text: String = doc
        .descendants()
        .filter(|n| n.is_text())
        .filter_map(|n| n.text())
        .collect();
    for name in &d.names {
        assert!(text.contains(name.as_str()), "{name} is labelled");
    }
    for s in &d.stages {
        assert!(
            text.contains(s.name.as_str()),
            "stage {} is labelled",
            s.name
        );
    }
}

#[test]
fn the_formed_mesh_renders_with_its_trajectories_and_pairs() {
    let rec = Recording::read(&fixture("mesh22-formed.mcap")).unwrap();
    let d = RunData::from_recording(&rec).unwrap();
    assert_eq!(d.names.len(), 4);
    assert_eq!(d.pairs.len(), 3);
    assert_eq!(d.pairs.iter().filter(|p| p.connected_at_end).count(), 3);
    // a pair may latch early, before its turn, and go from pending to
    // connected without executing
    assert!(d.pairs.iter().all(|p| !p.connected.is_empty()));
    assert!(d.pairs.iter().any(|p| !p.executing.is_empty()));
    assert_eq!(d.goal_overlay.len(), 4, "the goal is overlaid");
    assert!(d.tick_percentiles[0] > 0.0 && d.tick_percentiles[1] >= d.tick_percentiles[0]);
    let svg = report::svg(&rec).unwrap();
    check_svg(&svg, &d);
}

#[test]
fn the_blackout_run_renders_as_a_page_with_its_faults() {
    let path = fixture("line2-blackout.mcap");
    let out = std::env::temp_dir().join(format!("puzzleswarm-render-{}.html", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args([
            "render",
            path.to_str().unwrap(),
            "--html",
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let page = std::fs::read_to_string(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    assert!(page.starts_with("<!DOCTYPE html>") && page.trim_end().ends_with("</html>"));
    assert_eq!(page.matches("<svg").count(), 1, "one picture");
    let svg = &page[page.find("<svg").unwrap()..page.find("</svg>").unwrap() + 6];
    let rec = Recording::read(&path).unwrap();
    let d = RunData::from_recording(&rec).unwrap();
    check_svg(svg, &d);
    // the blackout is on the timeline and in the summary
    assert!(
        d.faults.iter().any(|f| f.kind == "blackout"),
        "{:?}",
        d.faults
    );
    assert!(svg.contains("blackout"));
    assert!(page.contains("blackout"));
    assert!(page.contains("p11") && page.contains("tick time"));
}

#[test]
fn a_file_that_is_not_a_recording_is_a_clear_error() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_puzzleswarm"))
        .args(["render", "Cargo.toml", "-o", "/dev/null"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("Cargo.toml"), "{err}");
}
