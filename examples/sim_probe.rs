#[path = "common/overrides.rs"]
mod overrides;

use puzzleswarm::sim::{run_formation, FormationCase};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(10);
    let cases: Vec<(String, usize)> = args
        .get(2)
        .map(|c| {
            c.split(' ')
                .map(|x| {
                    let (g, p) = x.split_once('/').unwrap();
                    (g.to_string(), p.parse().unwrap())
                })
                .collect()
        })
        .unwrap_or(vec![
            ("line:2".into(), 0),
            ("line:4".into(), 0),
            ("mesh:2,2".into(), 1),
            ("mesh:3,3".into(), 0),
        ]);
    for (g, p) in cases {
        let t0 = std::time::Instant::now();
        let mut ok = 0;
        let mut times = vec![];
        let mut coll = 0;
        let mut pops = 0;
        let mut fails = vec![];
        let mut collided = vec![];
        let list: Vec<u64> = std::env::var("PS_SEEDS")
            .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
            .unwrap_or((0..seeds).collect());
        for seed in list {
            let mut case = FormationCase::new(&g, p, seed);
            overrides::apply(&mut case);
            let r = run_formation(&case).unwrap();
            if std::env::var("PS_VERBOSE").is_ok() {
                println!("{g} pilots={p} seed {seed}: {r:?}");
            }
            if r.formed {
                ok += 1;
                times.push(r.time_to_formed.unwrap());
            } else {
                fails.push((seed, r.pairs_connected));
            }
            if r.hard_collisions > 0 {
                coll += 1;
                collided.push(seed);
            }
            pops += r.pop_outs;
        }
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!("{g:<10} pilots={p} formed {ok}/{seeds} median {:.1}s runs-with-hard-collisions {coll} pops {pops} wall {:.1}s fails {:?} collided {:?}", times.get(times.len()/2).copied().unwrap_or(f64::NAN), t0.elapsed().as_secs_f64(), fails, collided);
    }
}
