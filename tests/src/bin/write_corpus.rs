//! Writes the seeded corpus as spec files: `write-corpus DIR [COUNT]`
//! (default 100 random mpQPs) plus the unstable plants, one
//! `NAME.json` each, for `bench/corpus.sh` and other solvers.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next().map(PathBuf::from) else {
        eprintln!("usage: write-corpus DIR [COUNT]");
        return ExitCode::from(2);
    };
    let count: u64 = match args.next().map(|c| c.parse()) {
        None => 100,
        Some(Ok(c)) => c,
        Some(Err(e)) => {
            eprintln!("write-corpus: COUNT: {e}");
            return ExitCode::from(2);
        }
    };
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("write-corpus: {}: {e}", dir.display());
        return ExitCode::from(2);
    }
    let problems = conformance::corpus::random_corpus(count)
        .into_iter()
        .chain(conformance::corpus::unstable_plants());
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
