//! `my-swarm`: the whole `swarm` CLI (run, --in-process, sweep, bench, validate, and the
//! agent processes it spawns by re-executing itself) with one more policy,
//! `potential-field`.
use std::process::ExitCode;

use swarm_cli::PolicyRegistry;
use swarm_example_policy::{potential_field, PotentialField};

fn main() -> ExitCode {
    let registry = PolicyRegistry::builtin().with(potential_field::NAME, |context| {
        Ok(Box::new(PotentialField::new(context)?))
    });
    match registry {
        // user_crate!(): provenance records this crate and its git state.
        Ok(registry) => swarm_cli::main_for(registry, swarm_cli::user_crate!()),
        Err(e) => {
            eprintln!("my-swarm: {e}");
            ExitCode::from(3)
        }
    }
}
