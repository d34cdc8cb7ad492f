//! `handover handover` (to be written).

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print machine-readable JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`handover handover` is not implemented yet")
}
