//! Writes the seeded corpus as spec files: `write-corpus DIR [COUNT
//! [MPC_COUNT [SCALED_COUNT]]]` (default 100 random mpQPs, no random MPC
//! problems, none of them badly scaled) plus the unstable plants, one
//! `NAME.json` each, for `bench/corpus.sh`, `bench/random-mpc.sh`,
//! `scripts/random-mpc-campaign.sh` and other solvers.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next().map(PathBuf::from) else {
        eprintln!("usage: write-corpus DIR [COUNT [MPC_COUNT [SCALED_COUNT]]]");
        return ExitCode::from(2);
    };
    let mut count = |what: &str, default: u64| match args.next().map(|c| c.parse::<u64>()) {
        None => Some(default),
        Some(Ok(c)) => Some(c),
        Some(Err(e)) => {
            eprintln!("write-corpus: {what}: {e}");
            None
        }
    };
    let (Some(count), Some(mpc_count), Some(scaled_count)) = (
        count("COUNT", 100),
        count("MPC_COUNT", 0),
        count("SCALED_COUNT", 0),
    ) else {
        return ExitCode::from(2);
    };
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("write-corpus: {}: {e}", dir.display());
        return ExitCode::from(2);
    }
    let problems = conformance::corpus::random_corpus(count)
        .into_iter()
        .chain(conformance::corpus::unstable_plants())
        .chain(conformance::corpus::random_mpc_corpus(mpc_count))
        .chain((0..scaled_count).map(conformance::corpus::badly_scaled_mpc));
    for p in problems {
        let path = dir.join(format!("{}.json", p.name));
        let text = serde_json::to_string_pretty(&p.spec).unwrap_or_default() + "\n";
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("write-corpus: {}: {e}", path.display());
            return ExitCode::from(2);
        }
    }
    ExitCode::SUCCESS
}
