//! Declaring a model's variables once.
//!
//! A model writes each variable in one place: its name, shape, causality, variability, unit,
//! start, bounds and description (a [`crate::Decl`]), together with the field of the handle
//! struct that the model reads and writes it through. From that one list come the handle struct,
//! the declarations into the [`crate::Table`] in that order (which fixes the value references),
//! and therefore the XML, the dispatch and the docs. This is the idea of rust-fmi's `FmuModel`
//! derive; it is a declarative macro here because shoal's shapes (number of agents) and start
//! values are known only from the export configuration, at run time.
//!
//! - [`variables!`]: the handle struct of a model and its `declare` function.
//! - [`parameters!`]: a record of Real parameters (e.g. a vehicle's physical constants): the plain
//!   struct the physics uses, its defaults, its handle struct, and the reading of all of them,
//!   without positional lists.
//! - [`enumeration!`] and [`items!`]: a Rust enum as an FMI enumeration type, its item names and
//!   descriptions spelled once ([`crate::table::Item`]).

/// Declares a model's handle struct and the function that declares its variables.
///
/// ```
/// use fmu_core::{Decl, Table, Var};
/// fmu_core::variables! {
///     /// Handles of a tiny model.
///     #[derive(Debug, Clone)]
///     struct Vars;
///     names VarNames;
///     fn declare(table, n: usize);
///     {
///         /// The input.
///         u: Var<f64> = Decl::real("u[{}]").shape(&[n]).input().unit("m").start(0.0),
///         /// The output, element i depending on u[i].
///         y: Var<f64> = Decl::real("y[{}]").shape(&[n]).output().unit("m").depends_on_row(&[u]),
///     }
/// }
/// let mut t = Table::new();
/// let v = Vars::declare(&mut t, 2);
/// assert_eq!((v.u.len(), t.blocks[1].name(1)), (2, "y[2]".to_owned()));
/// assert_eq!(VarNames::declared().y.at(&[2]), "y[2]");
/// ```
///
/// Each field is declared, in order, by [`crate::table::Declaration::declare_in`] of its
/// expression; a later expression may use an earlier field's handle (`depends_on_row(&[u])`) and
/// the function's arguments.
#[macro_export]
macro_rules! variables {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident;
        names $names:ident;
        fn $declare:ident($table:ident $(, $arg:ident : $argty:ty)* $(,)?);
        {
            $( $(#[$fmeta:meta])* $fvis:vis $field:ident : $fty:ty =
                $head:ident $(:: $tail:ident)* ( $($args:tt)* ) $(. $method:ident ( $($margs:tt)* ))*
            ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $( $(#[$fmeta])* $fvis $field: $fty, )*
        }

        /// The name of every variable, as its declaration spells it (see [`crate::names`]);
        /// each field is documented by its declaration's `.doc(...)`.
        #[derive(Debug, Clone, Copy)]
        #[allow(dead_code, missing_docs)]
        pub struct $names {
            $( $(#[$fmeta])* pub $field: <$fty as $crate::names::Named>::Name, )*
        }

        impl $name {
            /// Declares every variable into the table, in field order (which fixes the value
            /// references), and returns the handles.
            #[allow(clippy::too_many_arguments)]
            $vis fn $declare($table: &mut $crate::Table $(, $arg: $argty)*) -> Self {
                $( let $field: $fty = $crate::table::Declaration::declare_in(
                    $head $(:: $tail)* ( $($args)* ) $(. $method ( $($margs)* ))*,
                    $table,
                ); )*
                $name { $( $field, )* }
            }

        }

        impl $names {
            /// The variables' names, as declared (without declaring them).
            #[allow(dead_code)]
            pub fn declared() -> Self {
                $names {
                    $( $field: <$fty as $crate::names::Named>::named(
                        $crate::__first_literal!($($args)*),
                    ), )*
                }
            }
        }
    };
}

/// A record of Real parameters: the plain struct (with its `Default`), a handle struct with one
/// `Var<f64>` per field, and the conversions between them, each parameter written once as
/// `field: f64 = default, "name", "unit", "description";`.
///
/// Generated: `impl Default for Record`, `Record::named()` (every parameter with its FMI name),
/// `Handles::get(&values) -> Record`, and `Record: Declaration<Handle = Handles>` (declaring
/// the record declares every field as a fixed parameter, starting at the record's values).
///
/// ```
/// use fmu_core::{Table, Var};
/// fmu_core::parameters! {
///     /// A wheel.
///     #[derive(Debug, Clone, Copy, PartialEq)]
///     pub struct Wheel;
///     /// Handles on the wheel's parameters.
///     #[derive(Debug, Clone, Copy)]
///     pub struct WheelVars;
///     {
///         /// Radius [m].
///         radius: f64 = 0.3, "wheel.r", "m", "wheel radius";
///         /// Mass [kg].
///         mass: f64 = 2.0, "wheel.m", "kg", "wheel mass";
///     }
/// }
/// let mut t = Table::new();
/// let vars: WheelVars = fmu_core::table::Declaration::declare_in(Wheel::default(), &mut t);
/// let values = t.start_values();
/// assert_eq!(vars.get(&values), Wheel::default());
/// assert_eq!(Wheel::default().named()[1], ("wheel.m", 2.0));
/// ```
#[macro_export]
macro_rules! parameters {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident;
        $(#[$hmeta:meta])*
        $hvis:vis struct $handles:ident;
        {
            $( $(#[$fmeta:meta])* $field:ident : f64 = $default:expr, $vname:literal, $unit:literal, $doc:literal );* $(;)?
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $( $(#[$fmeta])* pub $field: f64, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }

        impl $name {
            /// Every parameter with its variable name, in declaration order.
            pub fn named(&self) -> Vec<(&'static str, f64)> {
                vec![$( ($vname, self.$field), )*]
            }
        }

        $(#[$hmeta])*
        $hvis struct $handles {
            $( $field: $crate::Var<f64>, )*
        }

        impl $handles {
            /// The parameters' current values.
            pub fn get(&self, values: &$crate::Values) -> $name {
                $name { $( $field: self.$field.get(values), )* }
            }
        }

        impl $crate::names::Named for $handles {
            type Name = ();
            fn named(_: Option<&'static str>) {}
        }

        impl $crate::table::Declaration for $name {
            type Handle = $handles;
            fn declare_in(self, table: &mut $crate::Table) -> $handles {
                $handles {
                    $( $field: table.add(
                        $crate::Decl::real($vname)
                            .parameter()
                            .unit($unit)
                            .start(self.$field)
                            .doc($doc),
                    ), )*
                }
            }
        }
    };
}

/// Makes an existing fieldless enum an FMI enumeration type ([`crate::table::Item`]): items
/// numbered from 1 in the order written, each name and description spelled once.
///
/// ```
/// #[derive(Debug, Clone, Copy, PartialEq)]
/// enum Gear { Low, High }
/// fmu_core::items!(Gear = "Gear", "gear box setting" {
///     Low = "low": "first gear",
///     High = "high": "second gear",
/// });
/// use fmu_core::Item;
/// assert_eq!((Gear::High.item(), Gear::from_item(1)), (2, Some(Gear::Low)));
/// assert_eq!(Gear::ITEMS[1].0, "high");
/// ```
#[macro_export]
macro_rules! items {
    (
        $name:ty = $type_name:literal, $desc:literal {
            $( $variant:ident = $item:literal : $idesc:literal ),+ $(,)?
        }
    ) => {
        impl $crate::table::Item for $name {
            const TYPE_NAME: &'static str = $type_name;
            const DESCRIPTION: &'static str = $desc;
            const ITEMS: &'static [(&'static str, &'static str)] = &[$( ($item, $idesc), )+];
            fn from_item(value: i32) -> Option<Self> {
                const ALL: &[$name] = &[$( <$name>::$variant, )+];
                let i = usize::try_from(value).ok()?.checked_sub(1)?;
                ALL.get(i).copied()
            }
            fn item(self) -> i32 {
                const ALL: &[$name] = &[$( <$name>::$variant, )+];
                let i = ALL.iter().position(|v| *v == self).expect("every variant is an item");
                i as i32 + 1
            }
        }
    };
}

/// Defines a fieldless enum that is an FMI enumeration type: the enum and [`items!`] in one.
///
/// ```
/// fmu_core::enumeration! {
///     /// A gear box setting.
///     #[derive(Debug, Clone, Copy, PartialEq)]
///     pub enum Gear = "Gear", "gear box setting" {
///         /// First gear.
///         Low = "low": "first gear",
///         /// Second gear.
///         High = "high": "second gear",
///     }
/// }
/// use fmu_core::Item;
/// assert_eq!(Gear::from_item(2), Some(Gear::High));
/// ```
#[macro_export]
macro_rules! enumeration {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident = $type_name:literal, $desc:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $item:literal : $idesc:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $( $(#[$vmeta])* $variant, )+
        }
        $crate::items!($name = $type_name, $desc { $( $variant = $item : $idesc, )+ });
    };
}
