//! Futex wake-ups in shared memory: the tick board ([`board`]), which wakes every built-in
//! agent with one `FUTEX_WAKE` per tick and the world with one per answer it waits on.
//! External agents (the Python SDK on the `iceoryx2` PyPI wheel, `--agent-cmd`) keep their
//! drone's iceoryx2 events (`drone/<i>/tick`, `drone/<i>/wake`).
#![allow(unsafe_code)]

pub mod board;
mod sys;
