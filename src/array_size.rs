//! The sizes of FMI 3.0 arrays, read from a modelDescription.xml and bounded before anything of
//! that size is allocated: `check`'s short run and the master both count through [`Values`].
//!
//! A `<Dimension start="1000000000000"/>` takes 30 bytes of XML and declared 8 TB of values:
//! `check` aborted allocating them, and the master grew to 3 GB for `start="100000000"` before
//! it aborted; a product past 2^64 wrapped around to a small count. Every product is checked,
//! and the values of one FMU stay within [`MAX_VALUES`].

/// Most values the array and scalar variables of one FMI 3.0 FMU may hold in all: 2^24, six
/// times the 2.8 million of shoal's own largest export (flock.fmu of 100,000 agents, whose
/// largest arrays hold 600,000).
pub const MAX_VALUES: u64 = 1 << 24;

/// One `<Dimension>` of an array: its size and the attribute it comes from, as the error
/// quotes it (`start="600000"`, or `valueReference="70"` with the parameter's start).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Axis {
    /// The number of elements along it.
    pub size: u64,
    /// Where the size was read, e.g. `start="3"`.
    pub from: String,
}

impl Axis {
    /// A `<Dimension start="size"/>`.
    pub fn fixed(size: u64) -> Axis {
        Axis {
            size,
            from: format!("start=\"{size}\""),
        }
    }

    /// A `<Dimension valueReference="vr"/>`, sized by the start of that structural parameter.
    pub fn parameter(vr: u32, size: u64) -> Axis {
        Axis {
            size,
            from: format!("valueReference=\"{vr}\" (its start = {size})"),
        }
    }
}

/// A variable whose values, or the FMU's with it, exceed [`MAX_VALUES`]: the variable, its
/// `<Dimension>` attributes and the counts.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TooManyValues {
    /// One variable holds too many (`values` is `None` past 2^64).
    #[error(
        "{variable}: {}: {} values; shoal reads at most {MAX_VALUES} of one FMU",
        dimension_tags(dimensions),
        values.map_or("more than 2^64".to_owned(), |n| n.to_string())
    )]
    Variable {
        /// The variable.
        variable: String,
        /// Where each axis's size was read ([`Axis::from`]).
        dimensions: Vec<String>,
        /// Its number of values.
        values: Option<u64>,
    },
    /// With the variables before it, the FMU holds too many.
    #[error(
        "{variable}: {}: {values} values, {total} with the variables before it; shoal reads at most {MAX_VALUES} of one FMU",
        dimension_tags(dimensions)
    )]
    Total {
        /// The variable.
        variable: String,
        /// Where each axis's size was read.
        dimensions: Vec<String>,
        /// Its number of values.
        values: u64,
        /// The FMU's, with it.
        total: u64,
    },
}

/// `<Dimension start="3"> <Dimension ...>`, as the XML has them.
fn dimension_tags(dimensions: &[String]) -> String {
    let tags: Vec<String> = dimensions
        .iter()
        .map(|d| format!("<Dimension {d}>"))
        .collect();
    tags.join(" ")
}

/// The values counted so far of one FMU's variables.
#[derive(Debug, Default)]
pub struct Values {
    total: u64,
}

impl Values {
    /// The number of values of `variable` (1 for a scalar), counted in; an error naming the
    /// variable, its dimensions and the bound when it, or the FMU's total with it, exceeds
    /// [`MAX_VALUES`].
    pub fn add(&mut self, variable: &str, axes: &[Axis]) -> Result<usize, TooManyValues> {
        let dims = || axes.iter().map(|a| a.from.clone()).collect();
        let product = axes.iter().try_fold(1u64, |n, a| n.checked_mul(a.size));
        let Some(n) = product.filter(|&n| n <= MAX_VALUES) else {
            return Err(TooManyValues::Variable {
                variable: variable.to_owned(),
                dimensions: dims(),
                values: product,
            });
        };
        let total = self.total + n;
        if total > MAX_VALUES {
            return Err(TooManyValues::Total {
                variable: variable.to_owned(),
                dimensions: dims(),
                values: n,
                total,
            });
        }
        self.total = total;
        // (Within MAX_VALUES, so within usize.)
        Ok(n as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_counted_and_bounded() {
        let mut v = Values::default();
        assert_eq!(v.add("time", &[]), Ok(1));
        assert_eq!(
            v.add("agent.x", &[Axis::fixed(100_000), Axis::fixed(6)]),
            Ok(600_000)
        );
        let e = v
            .add("agent.y", &[Axis::fixed(1_000_000_000_000)])
            .unwrap_err();
        assert_eq!(
            e,
            TooManyValues::Variable {
                variable: "agent.y".into(),
                dimensions: vec!["start=\"1000000000000\"".into()],
                values: Some(1_000_000_000_000),
            }
        );
        assert_eq!(
            e.to_string(),
            "agent.y: <Dimension start=\"1000000000000\">: 1000000000000 values; shoal reads \
             at most 16777216 of one FMU"
        );
        // 2^64 - 1 times 3 wraps around in u64 arithmetic; here it is refused.
        let e = v
            .add("w", &[Axis::fixed(u64::MAX), Axis::parameter(70, 3)])
            .unwrap_err();
        assert!(matches!(e, TooManyValues::Variable { values: None, .. }));
        let e = e.to_string();
        assert!(
            e.starts_with(
                "w: <Dimension start=\"18446744073709551615\"> <Dimension valueReference=\"70\" \
                 (its start = 3)>: more than 2^64 values"
            ),
            "{e}"
        );
        // The total: what fits alone does not fit after the others.
        let e = v.add("big", &[Axis::fixed(MAX_VALUES)]).unwrap_err();
        assert!(matches!(
            e,
            TooManyValues::Total {
                total: 17_377_217,
                ..
            }
        ));
        let e = e.to_string();
        assert!(
            e.contains("16777216 values, 17377217 with the variables before it"),
            "{e}"
        );
        assert_eq!(v.add("small", &[Axis::fixed(2)]), Ok(2));
    }
}
