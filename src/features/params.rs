//! Detector parameters: one table per detector, which parses, validates,
//! prints and documents every parameter.
//!
//! Each detector's parameter struct (`OrbParams`, `SiftParams`, …) has a
//! `Default` equal to OpenCV's `create()` defaults and implements
//! [`Params`], whose [`Params::TABLE`] lists its parameters in OpenCV's
//! argument order. An entry ([`Param`]) gives the spec key, the OpenCV
//! argument name, a one-line doc, the type with its range or choices, and
//! the accessors of the field. From that one table:
//!
//! 1. [`Params::set`] parses `key=value` text (the detector specs of the
//!    [registry](super::registry));
//! 2. [`Params::validate`] checks a struct however it was made, with the
//!    same rule and the same message as the parser (each detector's `new`
//!    calls it), plus the rules that tie parameters together
//!    ([`Params::check_combination`]);
//! 3. [`Params::canonical`] writes the canonical spec that map and
//!    vocabulary files store;
//! 4. [`Params::describe`] lists keys, types, defaults and ranges for the
//!    docs and `vpr detectors`.
//!
//! This module depends on no detector and no registry: detectors import it,
//! the registry imports the detectors.
//!
//! ```
//! use vpr::features::orb::OrbParams;
//! use vpr::features::params::Params;
//!
//! let mut p = OrbParams::default();
//! p.set("nfeatures", "100")?;
//! assert_eq!(p.nfeatures, 100);
//! let parsed = p.set("wta_k", "5").unwrap_err().to_string();
//! let built = OrbParams { wta_k: 5, ..OrbParams::default() }.validate().unwrap_err().to_string();
//! assert_eq!(parsed, built);
//! assert!(built.contains("expected an integer in 2..=4"), "{built}");
//! # Ok::<(), vpr::Error>(())
//! ```

use crate::error::{Error, Result};

/// Bounds of a real parameter: `min < v` (or `min ≤ v`) and `v ≤ max`,
/// `v` finite. Infinite bounds leave that side open.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Smallest value (or infimum when `min_open`).
    pub min: f64,
    /// `true` when `min` itself is excluded.
    pub min_open: bool,
    /// Largest value accepted.
    pub max: f64,
}

impl Bounds {
    /// Any finite value.
    pub const FINITE: Bounds = Bounds {
        min: f64::NEG_INFINITY,
        min_open: false,
        max: f64::INFINITY,
    };

    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64) -> Bounds {
        Bounds {
            min,
            min_open: false,
            max,
        }
    }

    /// `(min, max]`.
    pub const fn above(min: f64, max: f64) -> Bounds {
        Bounds {
            min,
            min_open: true,
            max,
        }
    }

    fn contains(&self, v: f64) -> bool {
        let above = if self.min_open {
            v > self.min
        } else {
            v >= self.min
        };
        v.is_finite() && above && v <= self.max
    }

    /// `(0, 16]`, `[0, 1000000000000]` or `finite`.
    fn text(&self) -> String {
        if self.min == f64::NEG_INFINITY && self.max == f64::INFINITY {
            return "finite".to_string();
        }
        let open = if self.min_open { '(' } else { '[' };
        format!("{open}{}, {}]", self.min, self.max)
    }
}

/// The type of a parameter and the values it accepts.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// An integer in `min..=max`, written in decimal.
    Int {
        /// Smallest value.
        min: i64,
        /// Largest value.
        max: i64,
    },
    /// A real stored as `f32` (as OpenCV stores it), written in the shortest
    /// form that round-trips.
    F32(Bounds),
    /// A real stored as `f64`.
    F64(Bounds),
    /// `true` or `false`.
    Bool,
    /// One of these lower-case names (parsed case-insensitively).
    Choice(&'static [&'static str]),
}

impl Kind {
    /// `int`, `f32`, `f64`, `bool` or `choice`.
    pub fn type_name(&self) -> &'static str {
        match self {
            Kind::Int { .. } => "int",
            Kind::F32(_) => "f32",
            Kind::F64(_) => "f64",
            Kind::Bool => "bool",
            Kind::Choice(_) => "choice",
        }
    }

    /// The accepted values, short: `0..=255`, `(1, 16]`, `true|false`,
    /// `harris|fast`.
    pub fn range(&self) -> String {
        match self {
            Kind::Int { min, max } => format!("{min}..={max}"),
            Kind::F32(b) | Kind::F64(b) => b.text(),
            Kind::Bool => "true|false".to_string(),
            Kind::Choice(c) => c.join("|"),
        }
    }

    /// What an error says was expected: `an integer in 0..=255`, …
    fn expected(&self) -> String {
        match self {
            Kind::Int { min, max } => format!("an integer in {min}..={max}"),
            Kind::F32(b) | Kind::F64(b) if *b == Bounds::FINITE => "a finite number".to_string(),
            Kind::F32(b) | Kind::F64(b) => format!("a number in {}", b.text()),
            Kind::Bool => "true or false".to_string(),
            Kind::Choice(c) => format!("one of {}", c.join(", ")),
        }
    }
}

/// How a table entry reads and writes its field, by type.
#[doc(hidden)]
pub enum Access<P> {
    /// An integer field (read and written as `i64`).
    Int {
        /// Smallest value.
        min: i64,
        /// Largest value.
        max: i64,
        /// Reads the field.
        get: fn(&P) -> i64,
        /// Writes the field (the value is in range).
        set: fn(&mut P, i64),
    },
    /// An `f32` field.
    F32 {
        /// Accepted values.
        bounds: Bounds,
        /// Reads the field.
        get: fn(&P) -> f32,
        /// Writes the field.
        set: fn(&mut P, f32),
    },
    /// An `f64` field.
    F64 {
        /// Accepted values.
        bounds: Bounds,
        /// Reads the field.
        get: fn(&P) -> f64,
        /// Writes the field.
        set: fn(&mut P, f64),
    },
    /// A `bool` field.
    Bool {
        /// Reads the field.
        get: fn(&P) -> bool,
        /// Writes the field.
        set: fn(&mut P, bool),
    },
    /// An enumeration, by its index in `choices`.
    Choice {
        /// The names, in the order of the indices `get` and `set` use.
        choices: &'static [&'static str],
        /// The index of the field's value.
        get: fn(&P) -> usize,
        /// Writes the value of this index (below `choices.len()`).
        set: fn(&mut P, usize),
    },
}

/// One parameter of a detector: one row of its table.
#[doc(hidden)]
pub struct Param<P> {
    /// Spec key: OpenCV's argument name in snake_case.
    pub key: &'static str,
    /// OpenCV's argument name, as in `create()`.
    pub opencv: &'static str,
    /// One line: what it does.
    pub doc: &'static str,
    /// Type, range and accessors.
    pub access: Access<P>,
}

impl<P> Param<P> {
    /// The type and accepted values.
    pub fn kind(&self) -> Kind {
        match self.access {
            Access::Int { min, max, .. } => Kind::Int { min, max },
            Access::F32 { bounds, .. } => Kind::F32(bounds),
            Access::F64 { bounds, .. } => Kind::F64(bounds),
            Access::Bool { .. } => Kind::Bool,
            Access::Choice { choices, .. } => Kind::Choice(choices),
        }
    }

    /// The value of this parameter in `p`, as the canonical spec writes it.
    fn text(&self, p: &P) -> String {
        match &self.access {
            Access::Int { get, .. } => get(p).to_string(),
            Access::F32 { get, .. } => get(p).to_string(),
            Access::F64 { get, .. } => get(p).to_string(),
            Access::Bool { get, .. } => get(p).to_string(),
            Access::Choice { choices, get, .. } => {
                choices.get(get(p)).copied().unwrap_or("?").to_string()
            }
        }
    }

    /// `true` when the value in `p` is in range.
    fn holds(&self, p: &P) -> bool {
        match &self.access {
            Access::Int { min, max, get, .. } => (*min..=*max).contains(&get(p)),
            Access::F32 { bounds, get, .. } => bounds.contains(f64::from(get(p))),
            Access::F64 { bounds, get, .. } => bounds.contains(get(p)),
            Access::Bool { .. } => true,
            Access::Choice { choices, get, .. } => get(p) < choices.len(),
        }
    }

    /// Parses `text` and writes it into `p`; `false` if it does not parse
    /// or is out of range (then `p` is unchanged).
    fn parse_into(&self, p: &mut P, text: &str) -> bool {
        let t = text.trim();
        match &self.access {
            Access::Int { min, max, set, .. } => match t.parse::<i64>() {
                Ok(v) if (*min..=*max).contains(&v) => set(p, v),
                _ => return false,
            },
            Access::F32 { bounds, set, .. } => match t.parse::<f64>() {
                // Checked after the conversion, as `validate` sees it.
                Ok(v) if bounds.contains(f64::from(v as f32)) => set(p, v as f32),
                _ => return false,
            },
            Access::F64 { bounds, set, .. } => match t.parse::<f64>() {
                Ok(v) if bounds.contains(v) => set(p, v),
                _ => return false,
            },
            Access::Bool { set, .. } => match t {
                "true" => set(p, true),
                "false" => set(p, false),
                _ => return false,
            },
            Access::Choice { choices, set, .. } => {
                let lower = t.to_ascii_lowercase();
                match choices.iter().position(|c| *c == lower) {
                    Some(i) => set(p, i),
                    None => return false,
                }
            }
        }
        true
    }

    /// The error for the value `shown` of this parameter.
    fn error(&self, detector: &str, shown: &str) -> Error {
        let opencv = if self.opencv == self.key {
            String::new()
        } else {
            format!(" (OpenCV's `{}`)", self.opencv)
        };
        Error::invalid(format!(
            "detector `{detector}`: `{}={shown}`: expected {}{opencv}",
            self.key,
            self.kind().expected()
        ))
    }
}

/// One parameter described for people: [`Param`] without its accessors,
/// with its default.
#[doc(hidden)]
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// Spec key.
    pub key: &'static str,
    /// OpenCV's argument name.
    pub opencv: &'static str,
    /// One line: what it does.
    pub doc: &'static str,
    /// Type and accepted values.
    pub kind: Kind,
    /// OpenCV's default, as a spec writes it.
    pub default: String,
}

/// The parameters of a detector, settable by key from text, checked and
/// printed through one table.
///
/// Implemented by each detector's parameter struct, whose `Default` is
/// OpenCV's `create()` defaults.
pub trait Params: Default + Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// The registry name of the detector these parameters configure.
    const DETECTOR: &'static str;

    /// Every parameter, in OpenCV's argument order.
    const TABLE: &'static [Param<Self>];

    /// The rules between parameters, beyond each one's range: the message
    /// of the first one broken. None by default.
    fn check_combination(&self) -> std::result::Result<(), String> {
        Ok(())
    }

    /// Sets the parameter `key` from its text.
    ///
    /// Fails, naming the key and its range, on a value of the wrong type
    /// or outside the range [`Params::validate`] checks, and on a key not
    /// in the table (listing the valid keys).
    fn set(&mut self, key: &str, value: &str) -> Result<()> {
        let param = Self::TABLE
            .iter()
            .find(|p| p.key == key)
            .ok_or_else(|| unknown_key::<Self>(key))?;
        if param.parse_into(self, value) {
            Ok(())
        } else {
            Err(param.error(Self::DETECTOR, value.trim()))
        }
    }

    /// Checks every parameter against its range in the table, then
    /// [`Params::check_combination`]; the message of an out-of-range value
    /// is the one [`Params::set`] gives for it.
    fn validate(&self) -> Result<()> {
        if let Some(p) = Self::TABLE.iter().find(|p| !p.holds(self)) {
            return Err(p.error(Self::DETECTOR, &p.text(self)));
        }
        self.check_combination()
            .map_err(|e| Error::invalid(format!("detector `{}`: {e}", Self::DETECTOR)))
    }

    /// The current values as text, in table order; each round-trips
    /// through [`Params::set`].
    fn values(&self) -> Vec<String> {
        Self::TABLE.iter().map(|p| p.text(self)).collect()
    }

    /// The canonical spec `name:k1=v1,k2=v2,…` with every parameter.
    fn canonical(&self) -> String {
        let pairs: Vec<String> = Self::TABLE
            .iter()
            .map(|p| format!("{}={}", p.key, p.text(self)))
            .collect();
        if pairs.is_empty() {
            Self::DETECTOR.to_string()
        } else {
            format!("{}:{}", Self::DETECTOR, pairs.join(","))
        }
    }

    /// The table for people, with OpenCV's defaults.
    fn describe() -> Vec<ParamInfo> {
        let d = Self::default();
        Self::TABLE
            .iter()
            .map(|p| ParamInfo {
                key: p.key,
                opencv: p.opencv,
                doc: p.doc,
                kind: p.kind(),
                default: p.text(&d),
            })
            .collect()
    }
}

/// The spec keys of `P`, in table order.
#[doc(hidden)]
pub fn keys<P: Params>() -> Vec<&'static str> {
    P::TABLE.iter().map(|p| p.key).collect()
}

/// The error for a key that is not in `P`'s table.
fn unknown_key<P: Params>(key: &str) -> Error {
    Error::invalid(format!(
        "detector `{}`: unknown parameter `{key}` (valid keys: {})",
        P::DETECTOR,
        keys::<P>().join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Debug, Default, PartialEq)]
    struct Toy {
        n: u8,
        r: f32,
        b: bool,
        c: usize,
    }

    impl Params for Toy {
        const DETECTOR: &'static str = "toy";
        const TABLE: &'static [Param<Self>] = &[
            Param {
                key: "n",
                opencv: "N",
                doc: "a count",
                access: Access::Int {
                    min: 0,
                    max: 9,
                    get: |p| i64::from(p.n),
                    set: |p, v| p.n = v as u8,
                },
            },
            Param {
                key: "r",
                opencv: "r",
                doc: "a ratio",
                access: Access::F32 {
                    bounds: Bounds::above(0.0, 2.0),
                    get: |p| p.r,
                    set: |p, v| p.r = v,
                },
            },
            Param {
                key: "b",
                opencv: "b",
                doc: "a switch",
                access: Access::Bool {
                    get: |p| p.b,
                    set: |p, v| p.b = v,
                },
            },
            Param {
                key: "c",
                opencv: "c",
                doc: "a choice",
                access: Access::Choice {
                    choices: &["one", "two"],
                    get: |p| p.c,
                    set: |p, v| p.c = v,
                },
            },
        ];

        fn check_combination(&self) -> std::result::Result<(), String> {
            if self.b && self.n == 0 {
                Err("b needs n > 0".into())
            } else {
                Ok(())
            }
        }
    }

    #[test]
    fn parse_print_and_check_through_one_table() {
        let mut t = Toy::default();
        for (k, v) in [("n", " 3"), ("r", "1.5"), ("b", "true"), ("c", "TWO")] {
            t.set(k, v).unwrap();
        }
        assert_eq!(t.canonical(), "toy:n=3,r=1.5,b=true,c=two");
        assert!(t.validate().is_ok());
        let msg = |k: &str, v: &str| Toy::default().set(k, v).unwrap_err().to_string();
        assert_eq!(
            msg("n", "10"),
            "detector `toy`: `n=10`: expected an integer in 0..=9 (OpenCV's `N`)"
        );
        assert!(msg("n", "x").contains("`n=x`: expected an integer in 0..=9"));
        assert!(msg("r", "0").contains("expected a number in (0, 2]"));
        assert!(msg("r", "nan").contains("expected a number in (0, 2]"));
        assert!(msg("b", "yes").contains("expected true or false"));
        assert!(msg("c", "three").contains("expected one of one, two"));
        assert!(msg("z", "1").contains("unknown parameter `z` (valid keys: n, r, b, c)"));
        // A struct made in code fails with the parser's message.
        let built = Toy {
            n: 10,
            ..Toy::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(built.to_string(), msg("n", "10"));
        let r = Toy {
            r: 0.0,
            ..Toy::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(r.to_string(), msg("r", "0"));
        let both = Toy {
            b: true,
            r: 1.0,
            ..Toy::default()
        };
        assert_eq!(
            both.validate().unwrap_err().to_string(),
            "detector `toy`: b needs n > 0"
        );
    }

    #[test]
    fn describe_gives_types_ranges_and_defaults() {
        let d = Toy::describe();
        let row = |i: usize| {
            (
                d[i].kind.type_name(),
                d[i].kind.range(),
                d[i].default.clone(),
            )
        };
        assert_eq!(row(0), ("int", "0..=9".to_string(), "0".to_string()));
        assert_eq!(row(1), ("f32", "(0, 2]".to_string(), "0".to_string()));
        assert_eq!(
            row(2),
            ("bool", "true|false".to_string(), "false".to_string())
        );
        assert_eq!(row(3), ("choice", "one|two".to_string(), "one".to_string()));
        assert_eq!(Kind::F64(Bounds::FINITE).range(), "finite");
        assert_eq!(keys::<Toy>(), ["n", "r", "b", "c"]);
    }
}
