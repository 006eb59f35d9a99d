//! The attributes of a `ScalarVariable` (FMI 2.0 section 2.2.7) that both sides speak: the
//! exporter writes them from its variable table, the importer reads them from the XML.

/// Declares an attribute enum with its XML values, `as_str` and `from_attribute`.
macro_rules! attribute_enum {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $value:literal,)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant,)*
        }

        impl $name {
            /// The attribute value in modelDescription.xml.
            #[must_use]
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => $value,)*
                }
            }

            /// The variant of an attribute value (exact spelling), `None` for any other text.
            #[must_use]
            pub fn from_attribute(value: &str) -> Option<Self> {
                match value {
                    $($value => Some($name::$variant),)*
                    _ => None,
                }
            }
        }
    };
}

attribute_enum! {
    /// `causality`; absent means `local`.
    #[derive(Default)]
    Causality {
        /// `parameter`: set by the environment before initialization.
        Parameter = "parameter",
        /// `calculatedParameter`: computed from parameters.
        CalculatedParameter = "calculatedParameter",
        /// `input`.
        Input = "input",
        /// `output`.
        Output = "output",
        /// `local` (the default).
        #[default]
        Local = "local",
        /// `independent`: the independent variable (time).
        Independent = "independent",
    }
}

attribute_enum! {
    /// `variability`; absent means `continuous`.
    #[derive(Default)]
    Variability {
        /// `constant`.
        Constant = "constant",
        /// `fixed`: set before initialization, constant afterwards.
        Fixed = "fixed",
        /// `tunable`: may also change between communication steps.
        Tunable = "tunable",
        /// `discrete`: changes only at communication points (and events).
        Discrete = "discrete",
        /// `continuous` (Real only; the default).
        #[default]
        Continuous = "continuous",
    }
}

attribute_enum! {
    /// `initial`; absent means the default of the causality/variability pair.
    Initial {
        /// `exact`: the start value is the initial value.
        Exact = "exact",
        /// `approx`: the start value is a guess.
        Approx = "approx",
        /// `calculated`: computed during initialization; no start value.
        Calculated = "calculated",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attribute_values_round_trip() {
        for c in [
            Causality::Parameter,
            Causality::CalculatedParameter,
            Causality::Input,
            Causality::Output,
            Causality::Local,
            Causality::Independent,
        ] {
            assert_eq!(Causality::from_attribute(c.as_str()), Some(c));
        }
        for v in [
            Variability::Constant,
            Variability::Fixed,
            Variability::Tunable,
            Variability::Discrete,
            Variability::Continuous,
        ] {
            assert_eq!(Variability::from_attribute(v.as_str()), Some(v));
        }
        for i in [Initial::Exact, Initial::Approx, Initial::Calculated] {
            assert_eq!(Initial::from_attribute(i.as_str()), Some(i));
        }
        assert_eq!(Causality::from_attribute("Input"), None);
        assert_eq!(Causality::default(), Causality::Local);
        assert_eq!(Variability::default(), Variability::Continuous);
    }
}
