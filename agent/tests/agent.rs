//! The agent's integration tests, a module per file
//! (one binary: one link instead of one per file). The counting allocator's tests stay
//! apart in `alloc.rs`: a global allocator is per binary.

#[path = "bvc.rs"]
mod bvc;
#[path = "bvc_robust.rs"]
mod bvc_robust;
mod common;
#[path = "errors.rs"]
mod errors;
#[path = "kbend_fallback.rs"]
mod kbend_fallback;
#[path = "lp.rs"]
mod lp;
#[path = "orca_pairs.rs"]
mod orca_pairs;
#[path = "planner.rs"]
mod planner;
#[path = "planner_corpus.rs"]
mod planner_corpus;
#[path = "policies.rs"]
mod policies;
