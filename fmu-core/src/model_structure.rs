//! The value-reference lists of `ModelStructure` (FMI 2.0 section 2.2.8, FMI 3.0 section
//! 2.4.8), resolved from each block's declared [`crate::dependencies::Dependencies`], and their
//! checks: the methods of [`Table`] that the descriptions of both standards call.

use model_description::{Causality, Initial as FmiInitial};

use crate::dependencies::{Dependencies, Initial, On};
use crate::table::{Block, Table, TableError, Var};

impl Table {
    /// Declares that, at initialisation, `output` depends row by row on these parameter
    /// blocks only (besides its step inputs) instead of on every parameter. A method of the
    /// table, not of the declaration, so that the parameters may be declared after the output
    /// (their value references then stay where they were).
    pub fn initially_on_row<T, U>(&mut self, output: &Var<T>, parameters: &[&Var<U>]) {
        let on = parameters.iter().map(|v| On::Row(v.block())).collect();
        self.blocks[output.block()].dependencies.initial = Initial::Only(on);
    }

    /// Declares that, at initialisation, `output` depends on no parameter (besides its step
    /// inputs): its value there is a constant, such as a record of steps not yet taken.
    pub fn initially_constant<T>(&mut self, output: &Var<T>) {
        self.blocks[output.block()].dependencies.initial = Initial::Only(Vec::new());
    }

    /// The value references (sorted, each once) that element `j` of output block `b` depends
    /// on once initialised (`ModelStructure/Outputs`).
    pub fn step_dependencies(&self, b: usize, j: usize) -> Vec<u32> {
        let block = &self.blocks[b];
        let mut vrs = Vec::new();
        self.push_on(&mut vrs, block, j, &block.dependencies.step);
        vrs.sort_unstable();
        vrs.dedup();
        vrs
    }

    /// The value references (sorted, each once) that element `j` of output block `b` depends
    /// on in initialisation mode (`ModelStructure/InitialUnknowns`): its step inputs and its
    /// [`Initial`] parameters.
    pub fn initial_dependencies(&self, b: usize, j: usize) -> Vec<u32> {
        let block = &self.blocks[b];
        let mut vrs = Vec::new();
        self.push_on(&mut vrs, block, j, &block.dependencies.step);
        match &block.dependencies.initial {
            Initial::Parameters => {
                for p in self.blocks.iter().filter(|p| is_parameter(p)) {
                    // A member of a group reads its own row of the group's parameters only.
                    let elements = if block.group.is_some() && p.group == block.group {
                        p.row_elements(block.row(j))
                    } else {
                        0..p.len()
                    };
                    vrs.extend(elements.map(|k| p.first_vr + k as u32));
                }
            }
            Initial::Only(on) => self.push_on(&mut vrs, block, j, on),
        }
        vrs.sort_unstable();
        vrs.dedup();
        vrs
    }

    /// The value references of the whole blocks output block `b` depends on, once initialised
    /// (`initial == false`) or in initialisation mode: FMI 3.0's `Output` and `InitialUnknown`,
    /// whose dependencies are between whole (array) variables, a variable's reference being its
    /// block's first one (shoal claims no per-element dependencies, so [`On::Row`] widens to
    /// the whole block). Empty blocks are not variables and are left out.
    pub fn block_dependencies(&self, b: usize, initial: bool) -> Vec<u32> {
        let d = &self.blocks[b].dependencies;
        let mut on: Vec<usize> = d.step.iter().map(|o| o.block()).collect();
        if initial {
            match &d.initial {
                Initial::Parameters => {
                    on.extend((0..self.blocks.len()).filter(|&p| is_parameter(&self.blocks[p])))
                }
                Initial::Only(only) => on.extend(only.iter().map(|o| o.block())),
            }
        }
        let mut vrs: Vec<u32> = on
            .into_iter()
            .map(|p| &self.blocks[p])
            .filter(|p| !p.is_empty())
            .map(|p| p.first_vr)
            .collect();
        vrs.sort_unstable();
        vrs.dedup();
        vrs
    }

    /// Checks every output's dependencies: step ones on inputs, initial ones on parameters,
    /// rows only between arrays over the same first axis. The error names both variables.
    pub fn check_dependencies(&self) -> Result<(), TableError> {
        for block in &self.blocks {
            let d = &block.dependencies;
            if block.causality != Causality::Output {
                if *d != Dependencies::default() {
                    return Err(TableError::NotAnOutput {
                        variable: block.pattern.clone(),
                    });
                }
                continue;
            }
            let initial = match &d.initial {
                Initial::Parameters => &[][..],
                Initial::Only(on) => on,
            };
            for (on, want, what) in d
                .step
                .iter()
                .map(|o| (o, Causality::Input, "an input"))
                .chain(
                    initial
                        .iter()
                        .map(|o| (o, Causality::Parameter, "a parameter")),
                )
            {
                let Some(dep) = self.blocks.get(on.block()) else {
                    return Err(TableError::NoBlock {
                        variable: block.pattern.clone(),
                        block: on.block(),
                    });
                };
                if dep.causality != want || (want == Causality::Parameter && !is_parameter(dep)) {
                    return Err(TableError::WrongCausality {
                        variable: block.pattern.clone(),
                        on: dep.pattern.clone(),
                        what,
                    });
                }
                if matches!(on, On::Row(_))
                    && (block.shape.is_empty() || block.shape.first() != dep.shape.first())
                {
                    return Err(TableError::RowShape {
                        variable: block.pattern.clone(),
                        shape: block.shape.clone(),
                        on: dep.pattern.clone(),
                        on_shape: dep.shape.clone(),
                    });
                }
            }
        }
        Ok(())
    }

    fn push_on(&self, vrs: &mut Vec<u32>, block: &Block, j: usize, on: &[On]) {
        for o in on {
            let dep = &self.blocks[o.block()];
            let elements = match o {
                On::Row(_) => dep.row_elements(block.row(j)),
                On::All(_) => 0..dep.len(),
            };
            vrs.extend(elements.map(|k| dep.first_vr + k as u32));
        }
    }
}

/// A known at initialisation: a parameter with `initial="exact"` (fixed or tunable).
fn is_parameter(b: &Block) -> bool {
    b.causality == Causality::Parameter && b.initial == Some(FmiInitial::Exact)
}

#[cfg(test)]
mod tests {
    use crate::table::{Decl, Table, TableError};

    /// A small table: inputs u[i][k], a parameter p[i], a scalar parameter g, and outputs of
    /// every kind of declaration.
    fn table() -> (Table, [usize; 4]) {
        let mut t = Table::default();
        let u = t.add(Decl::real("u[{}][{}]").shape(&[2, 2]).input().start(0.0)); // vr 0..4
        let p = t.add(Decl::real("p[{}]").shape(&[2]).parameter().start(1.0)); // vr 4, 5
        let _g = t.add(Decl::real("g").parameter().start(1.0)); // vr 6
        let _l = t.add(Decl::real("local").start(0.0)); // vr 7
        let row = t.add(
            Decl::real("y[{}]")
                .shape(&[2])
                .output()
                .depends_on_row(&[u]),
        ); // 8, 9
        let sum = t.add(Decl::real("s").output().depends_on(&[u])); // 10
        let q = t.add(Decl::real("q[{}]").shape(&[2]).output()); // 11, 12
        let state = t.add(Decl::real("x").output()); // 13
        t.initially_on_row(&q, &[&p]);
        let blocks = [row.block(), sum.block(), q.block(), state.block()];
        (t, blocks)
    }

    #[test]
    fn value_references_of_each_kind() {
        let (t, [row, sum, q, state]) = table();
        t.check_dependencies().unwrap();
        assert_eq!(t.step_dependencies(row, 0), vec![0, 1]);
        assert_eq!(t.step_dependencies(row, 1), vec![2, 3]);
        assert_eq!(t.initial_dependencies(row, 1), vec![2, 3, 4, 5, 6]);
        assert_eq!(t.step_dependencies(sum, 0), vec![0, 1, 2, 3]);
        assert_eq!(t.initial_dependencies(sum, 0), vec![0, 1, 2, 3, 4, 5, 6]);
        assert_eq!(t.step_dependencies(q, 1), Vec::<u32>::new());
        assert_eq!(t.initial_dependencies(q, 0), vec![4]);
        assert_eq!(t.initial_dependencies(q, 1), vec![5]);
        assert_eq!(t.step_dependencies(state, 0), Vec::<u32>::new());
        assert_eq!(t.initial_dependencies(state, 0), vec![4, 5, 6]);
    }

    #[test]
    fn a_member_of_a_group_depends_on_its_own_row_and_the_shared_parameters() {
        let group = Some(("vehicle", 3));
        let mut t = Table::default();
        let p = t.add(
            Decl::real("x0[{}]")
                .shape(&[2])
                .parameter()
                .start(0.0)
                .repeated(group),
        ); // 0..6
        let _g = t.add(Decl::real("g").parameter().start(1.0)); // 6
        let y = t.add(Decl::real("y[{}]").shape(&[2]).output().repeated(group)); // 7..13
        let alone = t.add(Decl::real("s").output()); // 13
        t.check_dependencies().unwrap();
        assert_eq!(p.block(), 0);
        // vehicle[2].y[1] (element 2) on vehicle[2].x0[1..2] and g.
        assert_eq!(t.initial_dependencies(y.block(), 2), vec![2, 3, 6]);
        assert_eq!(t.initial_dependencies(y.block(), 5), vec![4, 5, 6]);
        // An output outside the group still depends on every parameter.
        assert_eq!(
            t.initial_dependencies(alone.block(), 0),
            (0..7).collect::<Vec<u32>>()
        );
    }

    #[test]
    fn whole_variables_for_fmi3() {
        let (t, [row, sum, q, state]) = table();
        assert_eq!(t.block_dependencies(row, false), vec![0]);
        assert_eq!(t.block_dependencies(row, true), vec![0, 4, 6]);
        assert_eq!(t.block_dependencies(sum, false), vec![0]);
        assert_eq!(t.block_dependencies(q, false), Vec::<u32>::new());
        assert_eq!(t.block_dependencies(q, true), vec![4]);
        assert_eq!(t.block_dependencies(state, true), vec![4, 6]);
    }

    #[test]
    fn wrong_declarations_are_named() {
        let mut t = Table::default();
        let p = t.add(Decl::real("p").parameter().start(1.0));
        t.add(Decl::real("y").output().depends_on(&[p]));
        let e = t.check_dependencies().unwrap_err();
        assert!(
            matches!(&e, TableError::WrongCausality { variable, on, what: "an input" } if variable == "y" && on == "p"),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .contains("variable y depends on p, which is not an input"),
            "{e}"
        );

        let mut t = Table::default();
        let u = t.add(Decl::real("u[{}]").shape(&[3]).input().start(0.0));
        t.add(Decl::real("y").output().depends_on_row(&[u]));
        let e = t.check_dependencies().unwrap_err();
        assert!(matches!(e, TableError::RowShape { .. }), "{e:?}");
        assert!(e.to_string().contains("same first axis"), "{e}");

        let mut t = Table::default();
        let u = t.add(Decl::real("u").input().start(0.0));
        let y = t.add(Decl::real("y").output());
        t.initially_on_row(&y, &[&u]);
        let e = t.check_dependencies().unwrap_err();
        assert!(e.to_string().contains("which is not a parameter"), "{e}");
    }
}
