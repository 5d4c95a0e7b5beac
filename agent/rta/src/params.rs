//! Constraint parameters, written and read by the same name.
//!
//! Each constraint declares its parameters once, with [`param_set!`]: a
//! struct of named `f64` fields (what the barrier code reads, so no table
//! position can swap meanings) together with each field's unit, valid
//! range and meaning (what operators see and what `set` validates). The
//! class-κ gains most barriers share are one `@gains` line.

/// Class-κ strengthening function α(h) = c₁h + c₃h³, with the reference's
/// steeper branch outside the safe set: 10·α(h) − 0.01 for h < 0.
// Polynomial strengthener, run-time-assurance (ACT3); negative branch per reference §6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alpha {
    pub c1: f64,
    pub c3: f64,
}

impl Alpha {
    #[inline]
    pub fn eval(&self, h: f64) -> f64 {
        let a = self.c1 * h + self.c3 * h * h * h;
        if h < 0.0 {
            10.0 * a - 0.01
        } else {
            a
        }
    }
}

/// Unit, range and meaning of one parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub min: f64,
    pub max: f64,
    pub doc: &'static str,
}

/// A tunable parameter as the operator sees it: value, default, unit,
/// valid range, meaning.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Param {
    pub name: &'static str,
    pub unit: &'static str,
    pub value: f64,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    pub doc: &'static str,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("constraint `{constraint}` has no parameter `{param}`; it has: {}", known.join(", "))]
    Unknown {
        constraint: String,
        param: String,
        known: Vec<&'static str>,
    },
    #[error("`{constraint}.{param}` = {value} {unit} rejected: must be in [{min}, {max}] {unit}; keeping {old}")]
    OutOfRange {
        constraint: String,
        param: String,
        value: f64,
        unit: &'static str,
        min: f64,
        max: f64,
        old: f64,
    },
}

/// A constraint's parameters: a struct of named values (made by
/// [`param_set!`]).
pub trait ParamSet: Copy + std::fmt::Debug + Send + Sync + 'static {
    /// Every field's unit, range and meaning, in declaration order.
    const SPECS: &'static [ParamSpec];
    /// The field called `name`.
    fn value_mut(&mut self, name: &str) -> Option<&mut f64>;
    /// The field called `name`.
    fn value(&self, name: &str) -> Option<f64>;
}

/// The class-κ gains of a barrier (the `@gains` fields).
pub trait Gains {
    /// α(h) = c1·h + c3·h³ and the bias added to h.
    fn gains(&self) -> (Alpha, f64);
}

/// Every parameter of `p` with `default`'s values as defaults.
pub fn table<P: ParamSet>(p: &P, default: &P) -> Vec<Param> {
    P::SPECS
        .iter()
        .map(|s| Param {
            name: s.name,
            unit: s.unit,
            value: p.value(s.name).unwrap_or(f64::NAN),
            default: default.value(s.name).unwrap_or(f64::NAN),
            min: s.min,
            max: s.max,
            doc: s.doc,
        })
        .collect()
}

/// Set parameter `name` of `p` (constraint `constraint`), validated against
/// its range; a bad value is rejected and the old one kept.
pub fn set<P: ParamSet>(
    p: &mut P,
    constraint: &str,
    name: &str,
    value: f64,
) -> Result<(), ParamError> {
    let spec = P::SPECS.iter().find(|s| s.name == name);
    let (Some(spec), Some(old)) = (spec, p.value(name)) else {
        return Err(ParamError::Unknown {
            constraint: constraint.to_string(),
            param: name.to_string(),
            known: P::SPECS.iter().map(|s| s.name).collect(),
        });
    };
    if !(value.is_finite() && value >= spec.min && value <= spec.max) {
        return Err(ParamError::OutOfRange {
            constraint: constraint.to_string(),
            param: name.to_string(),
            value,
            unit: spec.unit,
            min: spec.min,
            max: spec.max,
            old,
        });
    }
    if let Some(v) = p.value_mut(name) {
        *v = value;
    }
    Ok(())
}

/// Declare a constraint's parameter struct: each field an `f64` with its
/// unit, `[min, max]` range and meaning. `@gains` first adds the class-κ
/// gains `c1`, `c3` and the `bias` added to h (and implements [`Gains`]).
///
/// ```ignore
/// param_set! {
///     /// Parameters of the keep-in zone.
///     pub struct KeepInParams { @gains
///         r_max_m: "m" in [20.0, 1e5] => "maximum distance from the chief",
///     }
/// }
/// ```
#[macro_export]
macro_rules! param_set {
    ($(#[$meta:meta])* pub struct $name:ident { @gains $($rest:tt)* }) => {
        $crate::param_set! {
            $(#[$meta])* pub struct $name {
                c1: "1/s" in [0.0, 10.0] => "linear gain of the class-κ function α(h) = c1·h + c3·h³",
                c3: "1/s per unit h²" in [0.0, 10.0] => "cubic gain of the class-κ function",
                bias: "unit of h" in [-1.0, 0.0] => "added to h; a small negative value makes the constraint slightly conservative",
                $($rest)*
            }
        }
        impl $crate::params::Gains for $name {
            #[inline]
            fn gains(&self) -> ($crate::params::Alpha, f64) {
                ($crate::params::Alpha { c1: self.c1, c3: self.c3 }, self.bias)
            }
        }
    };
    ($(#[$meta:meta])* pub struct $name:ident {
        $($field:ident: $unit:literal in [$min:expr, $max:expr] => $doc:literal),+ $(,)?
    }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name {
            $(#[doc = $doc] pub $field: f64,)+
        }
        impl $crate::params::ParamSet for $name {
            const SPECS: &'static [$crate::params::ParamSpec] = &[
                $($crate::params::ParamSpec {
                    name: stringify!($field),
                    unit: $unit,
                    min: $min,
                    max: $max,
                    doc: $doc,
                },)+
            ];
            fn value_mut(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $(stringify!($field) => Some(&mut self.$field),)+
                    _ => None,
                }
            }
            fn value(&self, name: &str) -> Option<f64> {
                match name {
                    $(stringify!($field) => Some(self.$field),)+
                    _ => None,
                }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    param_set! {
        /// A test set.
        pub struct Probe { @gains
            radius_m: "m" in [1.0, 100.0] => "a radius",
        }
    }

    fn probe() -> Probe {
        Probe {
            c1: 0.1,
            c3: 0.01,
            bias: -1e-3,
            radius_m: 10.0,
        }
    }

    #[test]
    fn alpha_is_class_kappa_with_a_steeper_negative_branch() {
        let a = Alpha {
            c1: 0.01,
            c3: 0.001,
        };
        assert_eq!(a.eval(0.0), 0.0);
        assert!((a.eval(2.0) - (0.02 + 0.008)).abs() < 1e-15);
        // Strictly increasing across the boundary.
        let xs: Vec<f64> = (-50..=50).map(|i| i as f64 * 0.1).collect();
        assert!(xs.windows(2).all(|w| a.eval(w[1]) > a.eval(w[0])));
        assert!((a.eval(-1.0) - (10.0 * (-0.011) - 0.01)).abs() < 1e-15);
    }

    #[test]
    fn parameters_are_set_and_read_by_name_and_validated() {
        let mut p = probe();
        set(&mut p, "probe", "radius_m", 12.5).unwrap();
        assert_eq!(p.radius_m, 12.5);
        let e = set(&mut p, "probe", "radius_m", 1000.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("[1, 100] m") && e.contains("keeping 12.5"),
            "{e}"
        );
        assert_eq!(p.radius_m, 12.5);
        assert!(set(&mut p, "probe", "radius_m", f64::NAN).is_err());
        let e = set(&mut p, "probe", "nope", 1.0).unwrap_err().to_string();
        assert!(e.contains("c1, c3, bias, radius_m"), "{e}");
        let (alpha, bias) = p.gains();
        assert_eq!((alpha.c1, alpha.c3, bias), (0.1, 0.01, -1e-3));
        let t = table(&p, &probe());
        assert_eq!(
            t.iter().map(|x| x.name).collect::<Vec<_>>(),
            ["c1", "c3", "bias", "radius_m"]
        );
        assert_eq!((t[3].value, t[3].default, t[3].unit), (12.5, 10.0, "m"));
    }
}
