//! `mpcgen plot`: SVG of a partition slice (see issue 7).

/// Arguments of `mpcgen plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The law file (`NAME.law.json`).
    pub law: std::path::PathBuf,
}

/// Runs `mpcgen plot`.
pub fn run(_args: &PlotArgs) -> Result<(), crate::error::Error> {
    Err(crate::error::Error::input("plot", "not implemented yet"))
}
