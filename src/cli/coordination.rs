//! `garcia-twin coordination`: the θ-loop's delay margins against theory.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::common::{commit_unless_interrupted, stage_readme};
use super::output::outln;
use crate::studies::coordination;

#[derive(Debug, Clone, Args)]
pub struct CoordinationArgs {
    /// Rewrite the θ-loop tables between the markers in this Markdown file (docs/validation.md).
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
}

pub(super) fn cmd_coordination(a: &CoordinationArgs) -> anyhow::Result<ExitCode> {
    let table = coordination::table(&coordination::study());
    if let Some(md) = &a.readme {
        let staged = stage_readme(md, |text| coordination::replace_table(text, &table))?;
        if let Err(code) = commit_unless_interrupted(vec![staged], "no table written")? {
            return Ok(code);
        }
    }
    outln!("{table}");
    if let Some(md) = &a.readme {
        outln!("table written to {}", md.display());
    }
    Ok(ExitCode::SUCCESS)
}
