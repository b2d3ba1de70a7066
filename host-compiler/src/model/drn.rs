//! Storm DRN.
use super::*;
/// x
pub fn load_str(_n: &str, _t: &str, _o: &LoadOptions) -> Result<Mdp, ModelError> {
    Err(ModelError::TooLarge { what: "x" })
}
