//! The pure core (geometry, robot, plan, control, drive, mission, safety,
//! wire, events, stats and the calibration sweep's logic) uses no sockets,
//! clocks of its own, recording, rendering or simulator: a wrong-way
//! import fails here. Test code (after a file's `#[cfg(test)]`, and
//! `tests.rs` files) may use anything.

use std::path::{Path, PathBuf};

/// The core's source files and directories, under `src/`.
const CORE: &[&str] = &[
    "geometry.rs",
    "robot.rs",
    "plan",
    "control",
    "drive",
    "mission",
    "safety.rs",
    "wire",
    "events.rs",
    "stats.rs",
    "calibrate/sweep.rs",
];

/// What the core may not name.
const FORBIDDEN: &[&str] = &[
    "crate::record",
    "crate::station",
    "crate::report",
    "crate::replay",
    "crate::demo",
    "crate::sim",
    "crate::config",
    "tokio",
    "mcap",
    "plotters",
    "std::net",
    "Instant::now",
    "SystemTime",
];

fn rust_files(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        for e in std::fs::read_dir(p).unwrap() {
            rust_files(&e.unwrap().path(), out);
        }
    } else if p.extension().is_some_and(|x| x == "rs") && p.file_name().unwrap() != "tests.rs" {
        out.push(p.to_path_buf());
    }
}

#[test]
fn the_core_imports_nothing_outside_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    for c in CORE {
        rust_files(&src.join(c), &mut files);
    }
    assert!(files.len() > 20, "{files:?}");
    let mut found = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        for (n, line) in code.lines().enumerate() {
            let line = line.split("//").next().unwrap_or("");
            for word in FORBIDDEN {
                if line.contains(word) {
                    found.push(format!("{}:{}: {word}", f.display(), n + 1));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "the core reaches outside it:\n{}",
        found.join("\n")
    );
}
