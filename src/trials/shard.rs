//! Sharded runs: one of several disjoint parts of a run, for `--shard INDEX/COUNT`.

use serde::{Deserialize, Serialize};

/// One of `count` disjoint parts of a run (`--shard INDEX/COUNT`, INDEX from 0): the trials
/// (or recorded episodes) whose position k in the run has k mod COUNT = INDEX.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This part, 0 ≤ index < count.
    pub index: u32,
    /// Parts in all.
    pub count: u32,
}

impl Shard {
    /// The whole run, in one part.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Whether position `k` of the run belongs to this part.
    pub fn takes(self, k: usize) -> bool {
        k % self.count as usize == self.index as usize
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}` is not INDEX/COUNT with 0 ≤ INDEX < COUNT (e.g. 0/3)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}
