//! UMB, the unified Markov binary format (specification: the
//! `pmc-tools/umb` repository; `umbi` on PyPI reads and writes it): a tar
//! archive, plain or gzip-compressed, of an `index.json` and
//! little-endian binary arrays (state → choice and choice → branch CSR
//! offsets, branch targets and probabilities, choice actions, atomic
//! propositions, state valuations).
//!
//! Read ([`load_bytes`]): discrete-time DTMCs and MDPs with `double`,
//! `rational`, `double-interval` or `rational-interval` probabilities,
//! through [`MdpBuilder`](super::MdpBuilder) with the DRN reader's rules
//! (distribution rule, `--fix-deadlocks`, `--max-states`, interval
//! choices of [`super::interval`], the labels `init` and `deadlock`).
//! Choice action names come from the action string table (Storm's
//! `__NOLABEL__` becomes `""`; actions without strings are named by their
//! number); atomic propositions on states become labels named by their
//! alias (else their identifier); state valuations of one class of
//! `int`/`uint`/`bool` variables are kept. Rewards, branch actions and
//! other annotations are skipped. Continuous time, games, observations,
//! xz/bzip2/zstd compression and other format versions are refused.
//!
//! Written ([`write()`]): a gzip-compressed tar that `umbi` reads: `double`
//! (or `double-interval`) probabilities bit for bit, every action name
//! (the unlabelled `""` as `__NOLABEL__`, as in DRN),
//! every label but `init` (the initial states) as an atomic proposition
//! (`deadlock` only when some state has it), the valuations of a PRISM
//! model as 32-bit `int` variables.

mod arrays;
mod container;
mod index;
mod read;
mod write;

pub use read::load_bytes;
pub use write::write;

use super::error::ModelError;

/// A reading failure before it gets the file's name: what is wrong, the
/// member at fault and a hint.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Fail {
    member: Option<String>,
    message: String,
    help: Option<String>,
}

impl Fail {
    fn new(message: impl Into<String>) -> Fail {
        Fail {
            member: None,
            message: message.into(),
            help: None,
        }
    }

    fn member(mut self, member: &str) -> Fail {
        self.member = Some(member.to_string());
        self
    }

    fn help(mut self, help: impl Into<String>) -> Fail {
        self.help = Some(help.into());
        self
    }

    fn named(self, name: &str) -> ModelError {
        ModelError::Umb {
            name: name.to_string(),
            member: self.member,
            message: self.message,
            help: self.help,
        }
    }
}
