//! `puzzleswarm bench formation`: Monte Carlo of formation in the physics
//! world, in-process, from random unaligned, non-overlapping starts.

use super::runner::{run_formation, FormationCase, RunOutcome, SimError};
use serde::Serialize;
use std::fmt::Write as _;

/// The cases the issue asks for: each shape with 0 pilots, 1 at the front,
/// and 2 (front and back), like the paper's Sec. V-C.
pub fn default_cases() -> Vec<(String, usize)> {
    let shapes = [
        "line:2",
        "line:4",
        "line:6",
        "line:8",
        "mesh:2,2",
        "mesh:3,3",
        "mesh:3,3,3",
    ];
    shapes
        .iter()
        .flat_map(|s| (0..=2).map(move |p| (s.to_string(), p)))
        .collect()
}

/// Parses `line:4/1,mesh:2,2/0`-style lists: `SHAPE/PILOTS` joined by `;`.
pub fn parse_cases(text: &str) -> Result<Vec<(String, usize)>, String> {
    text.split(';')
        .filter(|s| !s.trim().is_empty())
        .map(|item| {
            let (shape, pilots) = item
                .trim()
                .rsplit_once('/')
                .ok_or_else(|| format!("`{item}`: expected SHAPE/PILOTS, e.g. mesh:2,2/1"))?;
            let pilots: usize = pilots
                .parse()
                .map_err(|_| format!("`{item}`: `{pilots}` is not a pilot count (0, 1 or 2)"))?;
            if pilots > 2 {
                return Err(format!("`{item}`: at most 2 pilots (front and back)"));
            }
            Ok((shape.to_string(), pilots))
        })
        .collect()
}

/// Summary of one case over all seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseSummary {
    /// Goal shape.
    pub goal: String,
    /// Pilots (0, 1 front, 2 front and back).
    pub pilots: usize,
    /// Seeds run.
    pub runs: usize,
    /// Fraction formed within the time limit.
    pub success_rate: f64,
    /// Median time to formed over successful runs, s.
    pub median_time: Option<f64>,
    /// 90th percentile time to formed over successful runs, s.
    pub p90_time: Option<f64>,
    /// Runs with at least one hard collision.
    pub runs_with_hard_collisions: usize,
    /// Hard collisions over all runs.
    pub hard_collisions: u64,
    /// Latches that popped over all runs.
    pub pop_outs: u64,
    /// QP fallbacks over all runs.
    pub qp_fallbacks: u64,
    /// Runs that ended with an accidental (non-goal) latch.
    pub runs_with_unplanned_latches: usize,
}

fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let k = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    Some(sorted[k.min(sorted.len() - 1)])
}

/// Summarises the outcomes of one case.
pub fn summarise(goal: &str, pilots: usize, outcomes: &[RunOutcome]) -> CaseSummary {
    let mut times: Vec<f64> = outcomes.iter().filter_map(|o| o.time_to_formed).collect();
    times.sort_by(|a, b| a.total_cmp(b));
    CaseSummary {
        goal: goal.to_string(),
        pilots,
        runs: outcomes.len(),
        success_rate: if outcomes.is_empty() {
            0.0
        } else {
            times.len() as f64 / outcomes.len() as f64
        },
        median_time: percentile(&times, 0.5),
        p90_time: percentile(&times, 0.9),
        runs_with_hard_collisions: outcomes.iter().filter(|o| o.hard_collisions > 0).count(),
        hard_collisions: outcomes.iter().map(|o| o.hard_collisions).sum(),
        pop_outs: outcomes.iter().map(|o| o.pop_outs).sum(),
        qp_fallbacks: outcomes.iter().map(|o| o.qp_fallbacks).sum(),
        runs_with_unplanned_latches: outcomes.iter().filter(|o| o.unplanned_latches > 0).count(),
    }
}

/// Runs `seeds` seeds of every case on `threads` threads. `configure` may
/// change each case before it runs (time limit, spread, ...).
pub fn run_cases(
    cases: &[(String, usize)],
    seeds: u64,
    threads: usize,
    configure: &(dyn Fn(&mut FormationCase) + Sync),
    mut progress: impl FnMut(&CaseSummary),
) -> Result<Vec<CaseSummary>, SimError> {
    let mut out = Vec::new();
    for (goal, pilots) in cases {
        let next = std::sync::atomic::AtomicU64::new(0);
        let results = std::sync::Mutex::new(Vec::new());
        let first_error = std::sync::Mutex::new(None);
        std::thread::scope(|s| {
            for _ in 0..threads.max(1) {
                s.spawn(|| loop {
                    let seed = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if seed >= seeds {
                        break;
                    }
                    let mut case = FormationCase::new(goal, *pilots, seed);
                    configure(&mut case);
                    match run_formation(&case) {
                        Ok(o) => results.lock().unwrap().push((seed, o)),
                        Err(e) => {
                            first_error.lock().unwrap().get_or_insert(e);
                            break;
                        }
                    }
                });
            }
        });
        if let Some(e) = first_error.into_inner().unwrap() {
            return Err(e);
        }
        let mut results = results.into_inner().unwrap();
        results.sort_by_key(|(seed, _)| *seed);
        let outcomes: Vec<RunOutcome> = results.into_iter().map(|(_, o)| o).collect();
        let summary = summarise(goal, *pilots, &outcomes);
        progress(&summary);
        out.push(summary);
    }
    Ok(out)
}

/// The table printed by `bench formation`.
pub fn render_table(rows: &[CaseSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>6} {:>5} {:>8} {:>9} {:>8} {:>10} {:>6} {:>9} {:>10}",
        "goal",
        "pilots",
        "runs",
        "success",
        "median s",
        "p90 s",
        "hard-coll.",
        "pops",
        "fallbacks",
        "accidental"
    );
    for r in rows {
        let t = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.1}"));
        let _ = writeln!(
            s,
            "{:<12} {:>6} {:>5} {:>7.0}% {:>9} {:>8} {:>10} {:>6} {:>9} {:>10}",
            r.goal,
            r.pilots,
            r.runs,
            100.0 * r.success_rate,
            t(r.median_time),
            t(r.p90_time),
            r.runs_with_hard_collisions,
            r.pop_outs,
            r.qp_fallbacks,
            r.runs_with_unplanned_latches
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_case_lists_and_summarises() {
        let c = parse_cases("line:4/1; mesh:2,2/0").unwrap();
        assert_eq!(
            c,
            vec![("line:4".to_string(), 1), ("mesh:2,2".to_string(), 0)]
        );
        assert!(parse_cases("line:4").is_err());
        assert!(parse_cases("line:4/3").is_err());
        assert_eq!(default_cases().len(), 21);
        let o = |t: Option<f64>, h: u64| RunOutcome {
            formed: t.is_some(),
            time_to_formed: t,
            hard_collisions: h,
            pop_outs: 1,
            qp_fallbacks: 0,
            ticks: 10,
            pairs_connected: 0,
            pairs_total: 1,
            unplanned_latches: 0,
        };
        let s = summarise(
            "line:2",
            0,
            &[
                o(Some(3.0), 0),
                o(None, 2),
                o(Some(1.0), 0),
                o(Some(2.0), 1),
            ],
        );
        assert_eq!(s.success_rate, 0.75);
        assert_eq!(s.median_time, Some(2.0));
        assert_eq!(s.p90_time, Some(3.0));
        assert_eq!(s.runs_with_hard_collisions, 2);
        assert_eq!(s.pop_outs, 4);
    }
}
