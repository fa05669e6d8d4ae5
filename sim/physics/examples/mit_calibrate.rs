//! Grid search of the table and tip friction on a MIT push file, printing the overall sim
//! errors per pair: `cargo run --release -p taskspace-physics --example mit_calibrate -- FILE
//! [surface,..] [tip,..]`. Used once to set `mit::CALIBRATED_*` on `abs-train.json` only.

use taskspace_physics::mit::{MitDataset, ReplayParams, replay};

fn list(arg: Option<String>, default: &[f64]) -> Vec<f64> {
    arg.map_or_else(
        || default.to_vec(),
        |s| s.split(',').map(|v| v.parse().expect("a number")).collect(),
    )
}

fn main() {
    let mut args = std::env::args().skip(1);
    let file = args.next().expect("FILE.json");
    let data = MitDataset::from_json(&std::fs::read_to_string(file).expect("readable file"))
        .expect("a MIT push file");
    let surfaces = list(args.next(), &[0.1, 0.15, 0.2, 0.25]);
    let tips = list(args.next(), &[0.1, 0.2, 0.25, 0.3, 0.4]);
    let dt = args
        .next()
        .map_or(1.0 / 240.0, |s| 1.0 / s.parse::<f64>().expect("Hz"));
    println!("surface tip | median_mm p90_mm median_deg p90_deg | score");
    for &surface_friction in &surfaces {
        for &tip_friction in &tips {
            let params = ReplayParams {
                surface_friction,
                tip_friction,
                dt,
                ..ReplayParams::default()
            };
            let r = replay(&data, &params).expect("replay");
            let s = r.overall.sim;
            let score =
                s.median_mm / 5.0 + s.median_deg / 5.0 + 0.25 * (s.p90_mm / 5.0 + s.p90_deg / 5.0);
            println!(
                "{surface_friction:.3} {tip_friction:.3} | {:.2} {:.2} {:.2} {:.2} | {score:.3}",
                s.median_mm, s.p90_mm, s.median_deg, s.p90_deg
            );
        }
    }
}
