//! Repository-level checks that belong to no single crate. The tests are
//! in `tests/tests/` (the README, examples and docs need no file outside
//! the repository); `tests/oracles/` holds the Python scripts the
//! differential tests of `host-compiler` run against Spot and Storm.
