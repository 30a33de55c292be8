//! `mpcgen inspect`: statistics of a law (see issue 7).

/// Arguments of `mpcgen inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The law file (`NAME.law.json`).
    pub law: std::path::PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `mpcgen inspect`.
pub fn run(_args: &InspectArgs) -> Result<(), crate::error::Error> {
    Err(crate::error::Error::input("inspect", "not implemented yet"))
}
