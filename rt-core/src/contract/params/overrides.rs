//! Loading a parameter set from TOML: the shape check of a table against the embedded default file (unknown,
//! missing and wrong-typed keys named by their full path), the merge of a partial override table over a base,
//! and the writing of a set back to TOML.

use super::error::ParamError;
use super::{EhaParams, DEFAULT_TOML};

fn parse_table(text: &str) -> Result<toml::Table, ParamError> {
    toml::from_str::<toml::Table>(text)
        .map_err(|e| ParamError::Syntax(e.to_string().trim_end().to_string()))
}

fn default_table() -> toml::Table {
    // The embedded file is part of the build, not user input; a test proves it parses.
    parse_table(DEFAULT_TOML).unwrap_or_default()
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date-time",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Whether `given` may stand where the schema has `schema` (an integer is a valid number).
fn same_kind(schema: &toml::Value, given: &toml::Value) -> bool {
    use toml::Value as V;
    matches!(
        (schema, given),
        (V::Float(_), V::Float(_) | V::Integer(_))
            | (V::Integer(_), V::Integer(_))
            | (V::Boolean(_), V::Boolean(_))
            | (V::String(_), V::String(_))
            | (V::Table(_), V::Table(_))
    )
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Keys added after parameter files were first written: a complete file may leave them out (older run
/// directories), and the field's serde default fills them in.
const DEFAULTED_KEYS: &[&str] = &[
    "inverter.hardware_trip_current_a",
    "inverter.short_circuit_current_a",
    "inverter.desat_time_s",
    "inverter.dc_link_stray_inductance_h",
    "faults.inter_turn_loop_inductance_h",
];

/// Compares `given` with the `schema` table: unknown keys and wrong types always, missing keys if `complete`
/// (except the [`DEFAULTED_KEYS`]).
fn check_shape(
    schema: &toml::Table,
    given: &toml::Table,
    prefix: &str,
    complete: bool,
) -> Result<(), ParamError> {
    for (key, value) in given {
        let path = join(prefix, key);
        let Some(expected) = schema.get(key) else {
            return Err(ParamError::UnknownKey { path });
        };
        if !same_kind(expected, value) {
            return Err(ParamError::WrongType {
                path,
                expected: type_name(expected),
                found: type_name(value),
            });
        }
        if let (toml::Value::Table(s), toml::Value::Table(g)) = (expected, value) {
            check_shape(s, g, &path, complete)?;
        }
    }
    if complete {
        for key in schema.keys() {
            if !given.contains_key(key) && !DEFAULTED_KEYS.contains(&join(prefix, key).as_str()) {
                return Err(ParamError::MissingKey {
                    path: join(prefix, key),
                });
            }
        }
    }
    Ok(())
}

/// Writes the leaves of `over` into `base` (both already shape-checked).
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

fn from_table(table: toml::Table) -> Result<EhaParams, ParamError> {
    let params: EhaParams = table
        .try_into()
        .map_err(|e: toml::de::Error| ParamError::Syntax(e.to_string()))?;
    params.validate()?;
    Ok(params)
}

impl EhaParams {
    /// A complete parameter file: every key present, no unknown key, every value in range.
    pub fn from_toml(text: &str) -> Result<Self, ParamError> {
        let given = parse_table(text)?;
        check_shape(&default_table(), &given, "", true)?;
        from_table(given)
    }

    /// A partial TOML table `overrides` merged over the complete file `base`: any key may be overridden,
    /// unknown keys and wrong types are refused, the result is validated as a whole.
    pub fn from_toml_with_overrides(base: &str, overrides: &str) -> Result<Self, ParamError> {
        let mut table = parse_table(base)?;
        check_shape(&default_table(), &table, "", true)?;
        let over = parse_table(overrides)?;
        check_shape(&table, &over, "", false)?;
        merge(&mut table, over);
        from_table(table)
    }

    /// This set with a partial TOML table merged over it.
    pub fn with_overrides(&self, overrides: &str) -> Result<Self, ParamError> {
        let mut table =
            toml::Table::try_from(self).map_err(|e| ParamError::Syntax(e.to_string()))?;
        let over = parse_table(overrides)?;
        check_shape(&default_table(), &over, "", false)?;
        merge(&mut table, over);
        from_table(table)
    }

    /// The set written as a TOML file (without the comments of the default file).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_is_refused_with_its_path() {
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jack]\nbore_mm = 100.0\n")
            .unwrap_err();
        assert_eq!(
            e,
            ParamError::UnknownKey {
                path: "jack.bore_mm".into()
            }
        );
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jacks]\nbore_m = 0.1\n")
            .unwrap_err();
        assert_eq!(
            e,
            ParamError::UnknownKey {
                path: "jacks".into()
            }
        );
        let e = EhaParams::from_toml_with_overrides(
            DEFAULT_TOML,
            "[sensors.motor_speed]\nsigma = 1.0\n",
        )
        .unwrap_err();
        assert_eq!(
            e,
            ParamError::UnknownKey {
                path: "sensors.motor_speed.sigma".into()
            }
        );
    }

    #[test]
    fn missing_key_is_refused_with_its_path() {
        let text = DEFAULT_TOML.replace("rod_mass_kg = 5.0", "");
        let e = EhaParams::from_toml(&text).unwrap_err();
        assert_eq!(
            e,
            ParamError::MissingKey {
                path: "jack.rod_mass_kg".into()
            }
        );
    }

    #[test]
    fn a_file_without_the_later_keys_loads_with_their_defaults() {
        // A run directory written before the inverter's short-circuit protection and the inter-turn loop had
        // parameters.
        let old: String = DEFAULT_TOML
            .lines()
            .filter(|l| {
                !DEFAULTED_KEYS
                    .iter()
                    .any(|k| l.starts_with(k.split_once('.').unwrap().1))
            })
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(
            old.lines().count() + DEFAULTED_KEYS.len(),
            DEFAULT_TOML.lines().count()
        );
        assert_eq!(EhaParams::from_toml(&old).unwrap(), EhaParams::nominal());
    }

    #[test]
    fn wrong_type_is_refused_with_its_path() {
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[jack]\nbore_m = \"big\"\n")
            .unwrap_err();
        assert!(
            matches!(e, ParamError::WrongType { ref path, .. } if path == "jack.bore_m"),
            "{e}"
        );
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "[pmsm]\npole_pairs = 4.5\n")
            .unwrap_err();
        assert!(
            matches!(e, ParamError::WrongType { ref path, .. } if path == "pmsm.pole_pairs"),
            "{e}"
        );
        let e = EhaParams::from_toml_with_overrides(DEFAULT_TOML, "jack = 3\n").unwrap_err();
        assert!(
            matches!(e, ParamError::WrongType { ref path, .. } if path == "jack"),
            "{e}"
        );
    }

    #[test]
    fn overrides_change_only_their_keys_and_integers_stand_for_numbers() {
        let p = EhaParams::from_toml_with_overrides(
            DEFAULT_TOML,
            "[pmsm]\nlq_h = 0.3e-3\n[sensors.jack_position]\nnoise_std = 1e-6\n[jack]\nrod_mass_kg = 6\n",
        )
        .unwrap();
        let d = EhaParams::nominal();
        assert_eq!(p.pmsm.lq_h, 0.3e-3);
        assert_eq!(p.pmsm.ld_h, d.pmsm.ld_h);
        assert_eq!(p.sensors.jack_position.noise_std, 1e-6);
        assert_eq!(p.jack.rod_mass_kg, 6.0);
        let q = d.with_overrides("[pmsm]\nlq_h = 0.3e-3\n[sensors.jack_position]\nnoise_std = 1e-6\n[jack]\nrod_mass_kg = 6\n").unwrap();
        assert_eq!(p, q);
    }

    #[test]
    fn round_trips_through_toml() {
        let d = EhaParams::nominal();
        assert_eq!(EhaParams::from_toml(&d.to_toml()).unwrap(), d);
    }

    #[test]
    fn syntax_errors_are_reported() {
        assert!(matches!(
            EhaParams::from_toml("[jack\n"),
            Err(ParamError::Syntax(_))
        ));
    }
}
