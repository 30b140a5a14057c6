//! Writes the recordings under `tests/data/` that `tests/recording.rs`
//! replays: `cargo run --release --example record_fixtures`.
//!
//! - `mesh22-formed.mcap`: the demo (seed 6) forming `mesh:2,2` with a pilot;
//! - `line2-blackout.mcap`: two robots forming `line:2` with the mocap
//!   stream paused for 1 s, 0.5 s into the run.
//!
//! Both come from the sim lab over loopback, so they differ in detail from
//! run to run (real sockets, real time); the tests assert on what they
//! hold, not on this build's commands, so they are written again only when
//! the recording format changes (`docs/recording.md`).

use puzzleswarm::demo::{run_demo, DemoOptions};
use std::path::PathBuf;

#[path = "../tests/support/line2_blackout.rs"]
mod line2_blackout;

async fn blackout(path: PathBuf) {
    let out = line2_blackout::record_line2_with_blackout(&path).await;
    println!(
        "{}: formed {} blackout stops {} {:?}",
        path.display(),
        out.formed,
        out.stats.blackout_stops,
        out.recording
    );
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let dir = PathBuf::from("tests/data");
    std::fs::create_dir_all(&dir).unwrap();
    let opts = DemoOptions {
        seed: 6,
        record: Some(dir.join("mesh22-formed.mcap")),
        // form only: the fixture is for replaying Alg. 3
        mission: Default::default(),
        ..DemoOptions::default()
    };
    let out = run_demo(&opts).await.unwrap().station;
    println!(
        "mesh22-formed.mcap: formed {} in {:?} s {:?}",
        out.formed, out.time_to_formed, out.recording
    );
    blackout(dir.join("line2-blackout.mcap")).await;
}
