//! Comparing two filter configurations on a recording: the same ESKF with its default
//! gravity noise and with a larger one, scored with BROAD's metric by `triaid-eval`.
//!
//! Run on a BROAD trial (or any recording with truth):
//! `cargo run --release --example compare_configs -- ../shared/data/broad/15_undisturbed_fast_translation_A.csv.gz`
//! Without an argument it simulates a recording first.
//!
//! Results on BROAD files: data from D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD - A
//! Benchmark for Robust Inertial Orientation Estimation", Data 6(7):72, 2021, CC BY 4.0,
//! converted to CSV for this project.

use triaid::filter::{Eskf, Variant};
use triaid::sensors::simulation::Simulation;
use triaid::sensors::trajectory::{SmoothRandom, SmoothRandomConfig};
use triaid::sensors::{Ah100b, Environment, Record};
use triaid_eval::{run_filter, RunOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let records: Vec<Record<f64>> = match std::env::args().nth(1) {
        Some(path) => triaid_eval::evaluate::load_recording(path.as_ref())?,
        None => {
            let motion = SmoothRandom::new(&SmoothRandomConfig {
                duration: 60.0,
                ..SmoothRandomConfig::default()
            });
            Simulation::new(motion, Environment::changchun(), Ah100b::default(), 9)?.collect()
        }
    };
    let base = Variant::EskfGyroVector
        .eskf_config::<f64>()
        .ok_or("not an ESKF variant")?;
    let mut loose = base;
    if let Some(g) = loose.gravity.as_mut() {
        g.noise_std *= 4.0;
    }
    for (label, config) in [("default", base), ("gravity noise x4", loose)] {
        let mut filter = Eskf::new(config)?;
        let run = run_filter(&mut filter, &records, RunOptions::default());
        let s = run.scores;
        println!(
            "{label:>17}: total {:.2} deg, heading {:.2} deg, inclination {:.2} deg, \
             {:.0} ns/sample, {} samples rejected",
            s.total_rmse_deg,
            s.heading_rmse_deg.unwrap_or(f64::NAN),
            s.inclination_rmse_deg,
            run.ns_per_sample,
            run.tally.rejected_samples
        );
    }
    Ok(())
}
