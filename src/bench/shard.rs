//! A deterministic part of a sweep (`asperity bench --shard K/N`), as
//! `cargo nextest --partition count:K/N` splits tests: the sweep's views
//! (its truth keys, in the order the expansion lists them) are dealt to
//! the N shards in turn, the i-th view (from 0) to shard `i % N + 1`. A
//! view stays whole within its shard, so the ratios between techniques on
//! it are measured in one process, on one device.

use super::config::Config;
use std::fmt;

/// Shard `index` of `count` (1 ≤ index ≤ count).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which shard, from 1.
    pub index: usize,
    /// How many shards the sweep is split into.
    pub count: usize,
}

/// The most shards a sweep is split into.
pub const MAX_SHARDS: usize = 10_000;

impl Shard {
    /// Parses `K/N`: the error names what is wrong with it.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = |why: &str| {
            format!("--shard '{s}': {why}; expected K/N with 1 <= K <= N <= {MAX_SHARDS}, e.g. 2/3")
        };
        let (k, n) = s.split_once('/').ok_or_else(|| bad("no '/'"))?;
        let number = |v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| bad(&format!("'{v}' is not a whole number")))
        };
        let (index, count) = (number(k)?, number(n)?);
        if count == 0 || count > MAX_SHARDS {
            return Err(bad("N out of range"));
        }
        if index == 0 || index > count {
            return Err(bad("K out of range"));
        }
        Ok(Shard { index, count })
    }

    /// The configurations of this shard, in the sweep's order.
    pub fn select<'a>(&self, configs: &'a [Config]) -> Vec<&'a Config> {
        let mut views: Vec<String> = Vec::new();
        configs
            .iter()
            .filter(|c| {
                let tk = c.truth_key();
                let i = match views.iter().position(|v| *v == tk) {
                    Some(i) => i,
                    None => {
                        views.push(tk);
                        views.len() - 1
                    }
                };
                i % self.count + 1 == self.index
            })
            .collect()
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_takes_k_of_n_and_refuses_the_rest_naming_it() {
        assert_eq!(Shard::parse("2/3"), Ok(Shard { index: 2, count: 3 }));
        for bad in ["0/3", "4/3", "1/0", "3", "a/2", "1/-2"] {
            let e = Shard::parse(bad).expect_err(bad);
            assert!(e.starts_with(&format!("--shard '{bad}'")), "{e}");
        }
    }
}
