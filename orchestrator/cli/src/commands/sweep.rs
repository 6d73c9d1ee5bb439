//! `swarm sweep FILE` and `swarm sweep merge`.
use std::sync::Arc;

use swarm_agent::PolicyRegistry;

use super::{print_out, CommandError};

pub(super) fn sweep_error(e: swarm_lab::sweep::SweepError) -> CommandError {
    if e.is_input() {
        CommandError::BadArgs(e.to_string())
    } else {
        anyhow::Error::from(e).into()
    }
}

/// `swarm sweep FILE [--shard K/N]` and `swarm sweep merge OUT DIR...`.
pub(super) fn sweep_command(
    cli: &swarm_lab::sweep::SweepCli,
    registry: &Arc<PolicyRegistry>,
) -> Result<(), CommandError> {
    if let Some(swarm_lab::sweep::SweepAction::Merge { out, dirs }) = &cli.action {
        let o = swarm_lab::sweep::merge(out, dirs).map_err(sweep_error)?;
        for (key, holders) in &o.duplicates {
            let names: Vec<String> = holders.iter().map(|h| h.display().to_string()).collect();
            eprintln!(
                "swarm sweep merge: duplicate case {key} in {} (kept the first)",
                names.join(", ")
            );
        }
        for key in &o.missing {
            eprintln!("swarm sweep merge: missing case {key}");
        }
        print_out(format_args!(
            "{}: {} of {} cases merged from {} folders ({} missing, {} duplicate); results.csv, losses.csv, summary.md and plots written",
            o.out.display(),
            o.rows,
            o.cases,
            dirs.len(),
            o.missing.len(),
            o.duplicates.len()
        ))?;
        if !o.missing.is_empty() {
            // An incomplete merge is not a success: exit 3 (fly the missing cases, merge again).
            return Err(anyhow::anyhow!(
                "{}: {} of {} cases missing (listed above)",
                o.out.display(),
                o.missing.len(),
                o.cases
            )
            .into());
        }
        return Ok(());
    }
    let args = cli.args().map_err(sweep_error)?;
    let o = swarm_lab::sweep::sweep(&args, registry).map_err(sweep_error)?;
    if !args.quiet {
        print_out(format_args!(
            "{}: {} cases ({} run now, {} failed); results.csv, summary.md and plots written",
            o.out.display(),
            o.cases,
            o.ran,
            o.failed
        ))?;
    }
    if o.failed > 0 {
        // A sweep with failed cases is not a success: exit 3 (a rerun retries them).
        return Err(anyhow::anyhow!(
            "{}: {} of {} cases failed (listed above; not in results.csv, so a rerun retries them)",
            args.file.display(),
            o.failed,
            o.ran
        )
        .into());
    }
    Ok(())
}
