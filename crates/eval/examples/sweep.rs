//! Scratch: evaluates candidate ESKF overlays (one TOML table per candidate) on recordings
//! and prints means and the leave-one-kind-out cross-validation.
use std::path::PathBuf;

use rayon::prelude::*;
use triaid_eval::crossval::ScoreTable;
use triaid_eval::evaluate::{evaluate_records, find_recordings, load_recording};
use triaid_eval::filters::build_filter_from_toml;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let filter = &args[1];
    let text = std::fs::read_to_string(&args[2]).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let cands: Vec<(String, String)> = table
        .iter()
        .map(|(k, v)| (k.clone(), toml::to_string(v.as_table().unwrap()).unwrap()))
        .collect();
    let files = find_recordings(&[PathBuf::from(&args[3])]).unwrap();
    let recs: Vec<_> = files
        .par_iter()
        .map(|f| load_recording(f).unwrap())
        .collect();
    let metric = args.get(4).map(|s| s.as_str()).unwrap_or("total");
    let jobs: Vec<(usize, usize)> = (0..files.len())
        .flat_map(|f| (0..cands.len()).map(move |c| (f, c)))
        .collect();
    let res: Vec<(usize, usize, triaid_eval::Scores)> = jobs
        .par_iter()
        .map(|&(f, c)| {
            let mut filt =
                build_filter_from_toml(filter, &cands[c].1, std::path::Path::new(&cands[c].0))
                    .unwrap();
            let r = evaluate_records("", filter, filt.as_mut(), &recs[f]);
            (f, c, r.scores)
        })
        .collect();
    let mut scores = vec![vec![0.0; cands.len()]; files.len()];
    let mut tab = vec![vec![(0.0, 0.0, 0.0); cands.len()]; files.len()];
    for (f, c, s) in res {
        let t = (
            s.total_rmse_deg,
            s.heading_rmse_deg.unwrap_or(f64::NAN),
            s.inclination_rmse_deg,
        );
        tab[f][c] = t;
        scores[f][c] = match metric {
            "inclination" => t.2,
            _ => t.0,
        };
    }
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    print!("{:40}", "trial");
    for (c, _) in &cands {
        print!(" {:>10}", &c[..c.len().min(10)]);
    }
    println!();
    for (f, n) in names.iter().enumerate() {
        let short = n.rsplit('/').next().unwrap();
        print!("{:40}", &short[..short.len().min(40)]);
        for c in 0..cands.len() {
            print!(" {:>10.2}", tab[f][c].0);
        }
        println!();
    }
    for (i, lab) in ["mean total", "mean heading", "mean incl"]
        .iter()
        .enumerate()
    {
        print!("{:40}", lab);
        for c in 0..cands.len() {
            let m: f64 =
                tab.iter().map(|r| [r[c].0, r[c].1, r[c].2][i]).sum::<f64>() / files.len() as f64;
            print!(" {:>10.3}", m);
        }
        println!();
    }
    let st = ScoreTable {
        candidates: cands.iter().map(|c| c.0.clone()).collect(),
        recordings: names,
        scores,
    };
    if let Some(cv) = st.cross_validate() {
        println!(
            "in-sample best {} {:.3}, cross-validated {:.3}",
            cv.in_sample_best, cv.in_sample_mean, cv.cross_validated_mean
        );
        for f in cv.folds {
            println!(
                "  {:20} n={} chosen {:12} held-out {:.3}",
                f.kind, f.recordings, f.chosen, f.held_out_mean
            );
        }
    }
}
