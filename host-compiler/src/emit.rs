//! Writing shield tables from synthesis results.
