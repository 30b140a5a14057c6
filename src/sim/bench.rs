//! `puzzleswarm bench formation`: Monte Carlo of formation in the physics
//! world, in-process, from random unaligned, non-overlapping starts.

use super::plant::Drawn;
use super::runner::{run_formation, FormationCase, RunOutcome, SimError};
use crate::stats::percentile;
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
    /// Runs in which the station finished its `form` stage while the world
    /// had not latched every goal pair in shape.
    pub false_formed: usize,
    /// The seeds that did not form (to trace with `examples/trace.rs`).
    pub failed_seeds: Vec<u64>,
    /// The drawn plant parameters the failures cluster on, most telling
    /// first (empty for the nominal plant or without failures).
    pub failure_clusters: Vec<Cluster>,
}

/// How the failure rate of a case differs between the low and the high
/// half of one drawn plant parameter's range (`sim::plant`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cluster {
    /// The parameter.
    pub name: String,
    /// Runs drawn in the lower half of its range, and how many failed.
    pub low: [usize; 2],
    /// Runs drawn in the upper half, and how many failed.
    pub high: [usize; 2],
}

impl Cluster {
    /// Failure rate in the upper half minus that in the lower half.
    pub fn difference(&self) -> f64 {
        let rate = |[runs, failed]: [usize; 2]| {
            if runs == 0 {
                0.0
            } else {
                failed as f64 / runs as f64
            }
        };
        rate(self.high) - rate(self.low)
    }

    /// `name high (3/10 vs 0/12 failed)`: the half where failures are
    /// more frequent first.
    pub fn describe(&self) -> String {
        let (half, a, b) = if self.difference() >= 0.0 {
            ("high", self.high, self.low)
        } else {
            ("low", self.low, self.high)
        };
        format!(
            "{} {half} ({}/{} vs {}/{} failed)",
            self.name, a[1], a[0], b[1], b[0]
        )
    }
}

/// The parameters whose halves differ most in failure rate (by at least
/// two failures' worth), most telling first; `runs` pairs each run's
/// failure with its drawn parameters.
pub fn failure_clusters(runs: &[(bool, &[Drawn])]) -> Vec<Cluster> {
    let failures = runs.iter().filter(|(failed, _)| *failed).count();
    if failures == 0 {
        return Vec::new();
    }
    let mut names: Vec<&'static str> = Vec::new();
    for (_, drawn) in runs {
        for d in *drawn {
            if !names.contains(&d.name) {
                names.push(d.name);
            }
        }
    }
    let mut out: Vec<Cluster> = names
        .into_iter()
        .map(|name| {
            let (mut low, mut high) = ([0, 0], [0, 0]);
            for (failed, drawn) in runs {
                if let Some(d) = drawn.iter().find(|d| d.name == name) {
                    let half = if d.position < 0.5 {
                        &mut low
                    } else {
                        &mut high
                    };
                    half[0] += 1;
                    half[1] += usize::from(*failed);
                }
            }
            Cluster {
                name: name.to_string(),
                low,
                high,
            }
        })
        .collect();
    out.sort_by(|a, b| b.difference().abs().total_cmp(&a.difference().abs()));
    let telling = 2.0 / runs.len() as f64;
    out.retain(|c| c.difference().abs() >= telling);
    out.truncate(3);
    out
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
        false_formed: outcomes
            .iter()
            .filter(|o| o.judged_formed && !o.formed)
            .count(),
        failed_seeds: outcomes
            .iter()
            .filter(|o| !o.formed)
            .map(|o| o.seed)
            .collect(),
        failure_clusters: failure_clusters(
            &outcomes
                .iter()
                .map(|o| (!o.formed, o.drawn.as_slice()))
                .collect::<Vec<_>>(),
        ),
    }
}

/// Runs `seeds` seeds of every case on `threads` threads. `configure` may
/// change each case before it runs (time limit, spread, ...).
pub fn run_cases(
    cases: &[(String, usize)],
    seeds: u64,
    threads: usize,
    configure: &(dyn Fn(&mut FormationCase) + Sync),
    progress: impl FnMut(&CaseSummary),
) -> Result<Vec<CaseSummary>, SimError> {
    run_seeds(
        cases,
        seeds,
        threads,
        configure,
        &run_formation,
        summarise,
        progress,
    )
}

/// `run` on `seeds` seeds of every case, on `threads` threads; each
/// case's outcomes (in seed order) summarised by `summary`.
pub fn run_seeds<T: Send, S>(
    cases: &[(String, usize)],
    seeds: u64,
    threads: usize,
    configure: &(dyn Fn(&mut FormationCase) + Sync),
    run: &(dyn Fn(&FormationCase) -> Result<T, SimError> + Sync),
    summary: impl Fn(&str, usize, &[T]) -> S,
    mut progress: impl FnMut(&S),
) -> Result<Vec<S>, SimError> {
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
                    match run(&case) {
                        Ok(o) => results
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push((seed, o)),
                        Err(e) => {
                            first_error
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .get_or_insert(e);
                            break;
                        }
                    }
                });
            }
        });
        if let Some(e) = first_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
            return Err(e);
        }
        let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
        results.sort_by_key(|(seed, _)| *seed);
        let outcomes: Vec<T> = results.into_iter().map(|(_, o)| o).collect();
        let row = summary(goal, *pilots, &outcomes);
        progress(&row);
        out.push(row);
    }
    Ok(out)
}

/// Summary of one case's mission runs (`bench formation --mission`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionSummary {
    /// Goal shape (the `[goal]` of `form` stages).
    pub goal: String,
    /// Pilots.
    pub pilots: usize,
    /// Seeds run.
    pub runs: usize,
    /// Fraction in which every stage finished.
    pub success_rate: f64,
    /// Fraction in which every `form` stage ended with the world holding
    /// every goal pair latched in shape (the station judges from poses).
    pub latched_rate: f64,
    /// Median and 90th percentile simulated time of successful missions, s.
    pub median_time: Option<f64>,
    /// See `median_time`.
    pub p90_time: Option<f64>,
    /// Runs with at least one hard collision.
    pub runs_with_hard_collisions: usize,
    /// Runs in which a robot fell into the gap.
    pub runs_with_falls: usize,
    /// Per stage (`index:kind`): runs that stopped there (failed or ran out
    /// of simulated time).
    pub stopped_at: std::collections::BTreeMap<String, usize>,
    /// The drawn plant parameters unfinished missions cluster on.
    pub failure_clusters: Vec<Cluster>,
}

/// Summarises mission runs.
pub fn summarise_missions(
    goal: &str,
    pilots: usize,
    runs: &[super::runner::MissionRun],
) -> MissionSummary {
    let mut times: Vec<f64> = runs
        .iter()
        .filter(|r| r.done)
        .filter_map(|r| r.stages.last().and_then(|s| s.ended_at))
        .collect();
    times.sort_by(|a, b| a.total_cmp(b));
    let mut stopped_at = std::collections::BTreeMap::new();
    for r in runs.iter().filter(|r| !r.done) {
        if let Some(s) = r
            .stages
            .iter()
            .find(|s| s.status != crate::mission::StageStatus::Done)
        {
            *stopped_at
                .entry(format!("{}:{}", s.index, s.kind))
                .or_insert(0) += 1;
        }
    }
    MissionSummary {
        goal: goal.to_string(),
        pilots,
        runs: runs.len(),
        success_rate: if runs.is_empty() {
            0.0
        } else {
            runs.iter().filter(|r| r.done).count() as f64 / runs.len() as f64
        },
        latched_rate: if runs.is_empty() {
            0.0
        } else {
            runs.iter()
                .filter(|r| {
                    !r.latched_when_formed.is_empty() && r.latched_when_formed.iter().all(|l| *l)
                })
                .count() as f64
                / runs.len() as f64
        },
        median_time: percentile(&times, 0.5),
        p90_time: percentile(&times, 0.9),
        runs_with_hard_collisions: runs.iter().filter(|r| r.hard_collisions > 0).count(),
        runs_with_falls: runs.iter().filter(|r| !r.falls.is_empty()).count(),
        stopped_at,
        failure_clusters: failure_clusters(
            &runs
                .iter()
                .map(|r| (!r.done, r.drawn.as_slice()))
                .collect::<Vec<_>>(),
        ),
    }
}

/// The table printed by `bench formation --mission`.
pub fn render_mission_table(rows: &[MissionSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>6} {:>5} {:>8} {:>8} {:>9} {:>8} {:>10} {:>6}  stopped at; failures cluster on",
        "goal", "pilots", "runs", "mission", "latched", "median s", "p90 s", "hard-coll.", "falls"
    );
    for r in rows {
        let t = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.1}"));
        let stops: Vec<String> = r
            .stopped_at
            .iter()
            .map(|(k, v)| format!("{k} ×{v}"))
            .collect();
        let _ = writeln!(
            s,
            "{:<12} {:>6} {:>5} {:>7.0}% {:>7.0}% {:>9} {:>8} {:>10} {:>6}  {}{}",
            r.goal,
            r.pilots,
            r.runs,
            100.0 * r.success_rate,
            100.0 * r.latched_rate,
            t(r.median_time),
            t(r.p90_time),
            r.runs_with_hard_collisions,
            r.runs_with_falls,
            stops.join(", "),
            clusters_text(&r.failure_clusters)
        );
    }
    s
}

/// `; a, b` for the clusters (empty without any).
fn clusters_text(clusters: &[Cluster]) -> String {
    if clusters.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = clusters.iter().map(Cluster::describe).collect();
    format!("; {}", parts.join(", "))
}

/// The table printed by `bench formation`.
pub fn render_table(rows: &[CaseSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>6} {:>5} {:>8} {:>9} {:>8} {:>10} {:>6} {:>9} {:>10} {:>6}  failures cluster on",
        "goal",
        "pilots",
        "runs",
        "success",
        "median s",
        "p90 s",
        "hard-coll.",
        "pops",
        "fallbacks",
        "accidental",
        "false"
    );
    for r in rows {
        let t = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.1}"));
        let _ = writeln!(
            s,
            "{:<12} {:>6} {:>5} {:>7.0}% {:>9} {:>8} {:>10} {:>6} {:>9} {:>10} {:>6}  {}",
            r.goal,
            r.pilots,
            r.runs,
            100.0 * r.success_rate,
            t(r.median_time),
            t(r.p90_time),
            r.runs_with_hard_collisions,
            r.pop_outs,
            r.qp_fallbacks,
            r.runs_with_unplanned_latches,
            r.false_formed,
            clusters_text(&r.failure_clusters).trim_start_matches("; ")
        );
    }
    for r in rows.iter().filter(|r| !r.failed_seeds.is_empty()) {
        let seeds: Vec<String> = r.failed_seeds.iter().map(u64::to_string).collect();
        let _ = writeln!(
            s,
            "not formed: {}/{} seeds {}",
            r.goal,
            r.pilots,
            seeds.join(" ")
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
            seed: h,
            formed: t.is_some(),
            time_to_formed: t,
            judged_formed: t.is_some(),
            hard_collisions: h,
            pop_outs: 1,
            qp_fallbacks: 0,
            releases: 0,
            ticks: 10,
            pairs_connected: 0,
            pairs_total: 1,
            unplanned_latches: 0,
            drawn: Vec::new(),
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
        assert_eq!(s.failed_seeds, vec![2]);
    }

    #[test]
    fn failures_cluster_on_the_half_of_a_range_where_they_happen() {
        let d = |lag: f64, noise: f64| {
            vec![
                Drawn {
                    name: "motor_tau",
                    value: lag,
                    position: lag,
                },
                Drawn {
                    name: "mocap_noise",
                    value: noise,
                    position: noise,
                },
            ]
        };
        // every slow motor fails, noise is spread evenly over both outcomes
        let draws: Vec<(bool, Vec<Drawn>)> = (0..20)
            .map(|k| {
                let lag = k as f64 / 20.0;
                let noise = (k % 2) as f64 * 0.9;
                (lag >= 0.7, d(lag, noise))
            })
            .collect();
        let runs: Vec<(bool, &[Drawn])> = draws.iter().map(|(f, d)| (*f, d.as_slice())).collect();
        let c = failure_clusters(&runs);
        assert_eq!(c[0].name, "motor_tau");
        assert_eq!(c[0].high, [10, 6]);
        assert_eq!(c[0].low, [10, 0]);
        assert!(c[0].describe().starts_with("motor_tau high (6/10"));
        assert!(c.iter().all(|c| c.name != "mocap_noise"), "{c:?}");
        let none: Vec<(bool, &[Drawn])> = runs.iter().map(|(_, d)| (false, *d)).collect();
        assert!(failure_clusters(&none).is_empty());
    }

    #[test]
    fn mission_summaries_count_where_runs_stopped() {
        use crate::mission::{StageResult, StageStatus};
        let stage = |index, kind, status, end| StageResult {
            index,
            kind,
            status,
            started_at: Some(0.0),
            ended_at: end,
            detail: String::new(),
            displacement_m: None,
            max_contact_error_m: None,
            broken_pairs: 0,
        };
        let run = |done: bool, latched: bool, stages| super::super::runner::MissionRun {
            done,
            failure: None,
            stages,
            time: 30.0,
            hard_collisions: 0,
            pop_log: Vec::new(),
            falls: Vec::new(),
            latched_when_formed: vec![latched],
            final_poses: Vec::new(),
            drawn: Vec::new(),
        };
        let ok = || {
            vec![
                stage(0, "form", StageStatus::Done, Some(10.0)),
                stage(1, "drive", StageStatus::Done, Some(14.0)),
            ]
        };
        let s = summarise_missions(
            "mesh:2,2",
            1,
            &[
                run(true, true, ok()),
                run(true, false, ok()),
                run(
                    false,
                    false,
                    vec![
                        stage(0, "form", StageStatus::Done, Some(10.0)),
                        stage(1, "drive", StageStatus::Failed, Some(70.0)),
                    ],
                ),
                run(
                    false,
                    false,
                    vec![stage(0, "form", StageStatus::Running, None)],
                ),
            ],
        );
        assert_eq!(s.success_rate, 0.5);
        assert_eq!(s.latched_rate, 0.25);
        assert_eq!(s.median_time, Some(14.0));
        assert_eq!(s.stopped_at.get("1:drive"), Some(&1));
        assert_eq!(s.stopped_at.get("0:form"), Some(&1));
        assert!(render_mission_table(&[s]).contains("1:drive ×1"));
    }
}
