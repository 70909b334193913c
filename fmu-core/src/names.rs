//! Variable names as typed constants, for the code that connects models (a master, a scenario
//! builder). A connection written as the string `"agent[3].grad[1]"` goes stale without a word
//! when the model renames its variable; one written as `FieldFmu`'s `names().grad.at(&[3, 1])`
//! is the model's own declaration, and a renamed or removed field is a compile error.
//! [`crate::variables!`] generates each model's names struct from its declarations.

/// The name pattern of a declared block: one `{}` per axis (`agent[{}].x[{}]`), none for a
/// scalar (`lambda2`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VarName(Option<&'static str>);

impl VarName {
    /// The name of a block declared with the pattern `pattern`.
    pub const fn new(pattern: &'static str) -> Self {
        VarName(Some(pattern))
    }

    /// The pattern, with its `{}`.
    ///
    /// # Panics
    /// For a block declared without a literal name (the declaration's first argument was not a
    /// string literal), which no model of this workspace has: a programming error.
    pub fn pattern(self) -> &'static str {
        self.0
            .expect("a variable declared without a literal name has no typed name")
    }

    /// The name of the element at the 1-based `index`, one per axis: `at(&[3, 1])` of
    /// `agent[{}].grad[{}]` is `agent[3].grad[1]`.
    ///
    /// # Panics
    /// When `index` has not one entry per `{}` of the pattern (a programming error).
    pub fn at(self, index: &[usize]) -> String {
        let pattern = self.pattern();
        let mut parts = pattern.split("{}");
        let mut out = String::from(parts.next().unwrap_or_default());
        let mut given = index.iter();
        for part in parts {
            let i = given
                .next()
                .unwrap_or_else(|| panic!("{pattern}: {} indices given", index.len()));
            out.push_str(&i.to_string());
            out.push_str(part);
        }
        assert!(
            given.next().is_none(),
            "{pattern}: {} indices given",
            index.len()
        );
        out
    }

    /// The name of member `member`'s element at `index` of a block declared with
    /// [`crate::Decl::repeated`] over `group`: `in_group("vehicle", 2, &[1])` of `x[{}]` is
    /// `vehicle[2].x[1]`, the name the repeated declaration gives that element (1-based).
    pub fn in_group(self, group: &str, member: usize, index: &[usize]) -> String {
        format!("{group}[{member}].{}", self.at(index))
    }

    /// The name of a scalar.
    ///
    /// # Panics
    /// For an array block (a programming error: it needs [`VarName::at`]).
    pub fn scalar(self) -> &'static str {
        let pattern = self.pattern();
        assert!(!pattern.contains("{}"), "{pattern} is an array: use at()");
        pattern
    }
}

/// A handle type and the name it is declared under: a [`crate::Var`]'s is a [`VarName`]; a
/// record of parameters ([`crate::parameters!`]) has none of its own (its fields' names are the
/// record's `named()`).
pub trait Named {
    /// What the names struct holds for this handle.
    type Name;
    /// The name from the declaration's literal (None when it had none).
    fn named(literal: Option<&'static str>) -> Self::Name;
}

impl<T> Named for crate::Var<T> {
    type Name = VarName;
    fn named(literal: Option<&'static str>) -> VarName {
        VarName(literal)
    }
}

/// The first argument of a declaration when it is a string literal (used by
/// [`crate::variables!`]).
#[doc(hidden)]
#[macro_export]
macro_rules! __first_literal {
    ($lit:literal $(, $($rest:tt)*)?) => {
        Some($lit)
    };
    ($($other:tt)*) => {
        None
    };
}

#[cfg(test)]
mod tests {
    use super::VarName;

    #[test]
    fn names_are_expanded_with_one_based_indices() {
        let grad = VarName::new("agent[{}].grad[{}]");
        assert_eq!(grad.at(&[3, 1]), "agent[3].grad[1]");
        assert_eq!(VarName::new("lambda2").scalar(), "lambda2");
        assert_eq!(VarName::new("f").at(&[]), "f");
    }

    #[test]
    fn a_repeated_block_is_named_as_in_group_spells_it() {
        let mut t = crate::Table::new();
        let x = t.add(
            crate::Decl::real("x[{}]")
                .shape(&[3])
                .starts(vec![1.0, 2.0, 3.0])
                .repeated(Some(("vehicle", 2))),
        );
        let single = t.add(
            crate::Decl::real("f")
                .start(4.0)
                .repeated(Some(("vehicle", 2))),
        );
        let kept = t.add(crate::Decl::real("g").start(5.0).repeated(None));
        let block = &t.blocks[0];
        assert_eq!(block.shape, [2, 3]);
        let name = VarName::new("x[{}]");
        for (j, (m, k)) in [(1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (2, 3)]
            .into_iter()
            .enumerate()
        {
            assert_eq!(block.name(j), name.in_group("vehicle", m, &[k]));
        }
        assert_eq!(
            t.blocks[1].name(1),
            VarName::new("f").in_group("vehicle", 2, &[])
        );
        assert_eq!(t.blocks[2].name(0), "g");
        let values = t.start_values();
        assert_eq!(x.of(&values), [1.0, 2.0, 3.0, 1.0, 2.0, 3.0]);
        assert_eq!(single.of(&values), [4.0, 4.0]);
        assert_eq!(kept.of(&values), [5.0]);
    }

    #[test]
    #[should_panic(expected = "1 indices given")]
    fn too_few_indices_is_a_programming_error() {
        VarName::new("agent[{}].grad[{}]").at(&[1]);
    }
}
