//! Shield synthesis: product MDP, winning region, allowed actions.
