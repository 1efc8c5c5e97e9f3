//! The payloads of the channels of docs/DESIGN.md section 3: fixed-size `#[repr(C)]` types, each with a versioned
//! iceoryx2 type name (`eha::SensorsV1`, ...), one file per channel: [`sensors`], [`commands`], [`status`],
//! [`interlock`], [`telemetry`]. This module holds what they share: the layout rules, the [`Payload`] trait
//! with its field table, [`Ticked`], and the macros that define a payload and its `u32` codes.
//! `rt-core/PAYLOADS.md` gives every field's offset, type, unit and meaning for programs written outside this
//! workspace; a unit test below checks that document against the layout the compiler produced.
//!
//! Layout rules, so that an outside reader can rely on them:
//! - only `u64`, `f64` and `u32` fields (and arrays of them, and nested `#[repr(C)]` structs of them),
//!   little-endian (x86-64), natural alignment, 8-byte aligned structs whose size is a multiple of 8;
//! - no implicit padding: where a `u32` would leave a hole, an explicit `reserved` field fills it and is
//!   written 0. Compile-time asserts beside each type fix its size; [`Payload::FIELDS`] lists every field
//!   (a nested struct's fields under dotted names, `plant.heartbeat`) with its offset from
//!   `core::mem::offset_of!`, and a test checks that the fields tile the struct exactly;
//! - flags and booleans are `u32`, never Rust `bool` or `enum` (a foreign writer could put any bit pattern in
//!   shared memory, which is undefined behaviour for those types). Booleans are "1 = true"; readers treat
//!   any other value as the fail-safe meaning documented on the field;
//! - times are CLOCK_MONOTONIC nanoseconds of the machine (the only clock read for timing, docs/DESIGN.md
//!   section 1); ticks are the logical tick numbers of the 10 kHz base rate;
//! - a change of layout or meaning is a new type (`SensorsV2`) with a new type name: iceoryx2 refuses to
//!   connect ports whose type name, size or alignment differ, so an old reader fails loudly, never silently.
//!   Renaming a field in Rust without moving a byte is neither.

/// One field of a payload: what `rt-core/PAYLOADS.md` documents, as the compiler laid it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldInfo {
    /// The field's name; a field of a nested struct is `outer.inner`.
    pub name: &'static str,
    /// Byte offset from the start of the payload.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// The Rust type as written in the struct (`u64`, `f64`, `u32`, `[f64; 64]`).
    pub ty: &'static str,
}

/// A channel payload: plain data that iceoryx2 may place in shared memory.
pub trait Payload:
    iceoryx2::prelude::ZeroCopySend + Copy + core::fmt::Debug + Default + Send + Sync + 'static
{
    /// The versioned iceoryx2 type name (the `#[type_name]` of the type).
    const TYPE_NAME: &'static str;
    /// Every field in declaration (and offset) order, the fields of a nested struct in place of it.
    const FIELDS: &'static [FieldInfo];
}

/// A payload that carries a logical tick, so a subscriber can look up the sample of a given tick.
pub trait Ticked {
    fn tick(&self) -> u64;
}

/// How many fields `pieces` hold together (the length of [`join_fields`]' result).
pub(crate) const fn fields_len(pieces: &[&[FieldInfo]]) -> usize {
    let mut n = 0;
    let mut p = 0;
    while p < pieces.len() {
        n += pieces[p].len();
        p += 1;
    }
    n
}

/// The fields of `pieces` one after the other: how [`payload!`] builds a field table with nested structs
/// in it at compile time. `N` must be [`fields_len`] of `pieces`.
pub(crate) const fn join_fields<const N: usize>(pieces: &[&[FieldInfo]]) -> [FieldInfo; N] {
    let mut out = [FieldInfo {
        name: "",
        offset: 0,
        size: 0,
        ty: "",
    }; N];
    let mut n = 0;
    let mut p = 0;
    while p < pieces.len() {
        let mut i = 0;
        while i < pieces[p].len() {
            out[n] = pieces[p][i];
            n += 1;
            i += 1;
        }
        p += 1;
    }
    assert!(n == N, "join_fields: N is not the number of fields");
    out
}

/// Defines a payload struct (derives included) and its [`Payload`] implementation, field table and all. A
/// field written `pub name: Type as list_macro,` is a nested struct whose fields `list_macro!` lists (see
/// [`nested_struct!`]): the table holds them as `name.field` in its place.
macro_rules! payload {
    (@piece $name:ident, $field:ident, $ty:ty) => {
        &[$crate::contract::payloads::FieldInfo {
            name: stringify!($field),
            offset: ::core::mem::offset_of!($name, $field),
            size: ::core::mem::size_of::<$ty>(),
            ty: stringify!($ty),
        }]
    };
    (@piece $name:ident, $field:ident, $ty:ty, $nested:ident) => {
        $nested!(nested_fields!($name, $field))
    };
    (
        $(#[$attr:meta])*
        type_name = $type_name:literal;
        pub struct $name:ident {
            $( $(#[$fattr:meta])* pub $field:ident : $ty:ty $(as $nested:ident)?, )*
        }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Copy, PartialEq, ::iceoryx2::prelude::ZeroCopySend)]
        #[type_name($type_name)]
        #[repr(C)]
        pub struct $name {
            $( $(#[$fattr])* pub $field: $ty, )*
        }

        impl $crate::contract::payloads::Payload for $name {
            const TYPE_NAME: &'static str = $type_name;
            const FIELDS: &'static [$crate::contract::payloads::FieldInfo] = {
                use $crate::contract::payloads::{fields_len, join_fields, FieldInfo};
                const PIECES: &[&[FieldInfo]] = &[ $( payload!(@piece $name, $field, $ty $(, $nested)?), )* ];
                const ALL: [FieldInfo; fields_len(PIECES)] = join_fields(PIECES);
                &ALL
            };
        }
    };
}

/// Defines a plain `#[repr(C)]` struct to nest in payloads, from a field list macro that calls
/// `$callback! { ARGS { fields } }` (see `telemetry::loop_figures_fields`), so that the list is written once.
macro_rules! nested_struct {
    (
        $(#[$attr:meta])*
        $name:ident { $( $(#[$fattr:meta])* $field:ident : $ty:ty, )* }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ::iceoryx2::prelude::ZeroCopySend)]
        #[repr(C)]
        pub struct $name {
            $( $(#[$fattr])* pub $field: $ty, )*
        }
    };
}

/// The field table entries of the nested struct in field `$field` of payload `$outer`, named `field.inner`
/// (called by a field list macro, from [`payload!`]).
macro_rules! nested_fields {
    (
        $outer:ident, $field:ident { $( $(#[$fattr:meta])* $inner:ident : $ty:ty, )* }
    ) => {
        &[ $( $crate::contract::payloads::FieldInfo {
            name: concat!(stringify!($field), ".", stringify!($inner)),
            offset: ::core::mem::offset_of!($outer, $field.$inner),
            size: ::core::mem::size_of::<$ty>(),
            ty: stringify!($ty),
        }, )* ]
    };
}

/// Defines a `u32`-coded enum with `as_u32`, `from_u32` (unknown values give `None`) and a name.
macro_rules! code_enum {
    (
        $(#[$attr:meta])*
        pub enum $name:ident { $( $(#[$vattr:meta])* $variant:ident = $value:literal => $text:literal, )* }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name { $( $(#[$vattr])* $variant = $value, )* }

        impl $name {
            /// Every value, in code order.
            pub const ALL: &'static [$name] = &[$( $name::$variant, )*];
            /// The code written into the payload.
            pub const fn as_u32(self) -> u32 {
                self as u32
            }
            /// The value of a code read from a payload; `None` for a code this version does not know.
            pub const fn from_u32(code: u32) -> Option<$name> {
                match code {
                    $( $value => Some($name::$variant), )*
                    _ => None,
                }
            }
            /// Lower-case name, as reports print it.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )*
                }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

pub mod commands;
pub mod interlock;
pub mod sensors;
pub mod status;
pub mod telemetry;

pub use commands::{command_flags, CommandsV2};
pub use interlock::{InterlockLayer, InterlockReason, InterlockV1, SupervisorCommand};
pub use sensors::{plant_flags, SensorsV1};
pub use status::{ProcessRole, ProcessState, StatusV3};
pub use telemetry::{LoopFigures, TelemetryV2, TELEMETRY_MAX_SIGNALS};

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::size_of;
    use iceoryx2::prelude::ZeroCopySend;

    fn check_tiling<T: Payload>() {
        let mut next = 0;
        for f in T::FIELDS {
            assert_eq!(
                f.offset,
                next,
                "{}: hole or overlap before {}",
                T::TYPE_NAME,
                f.name
            );
            next = f.offset + f.size;
        }
        assert_eq!(next, size_of::<T>(), "{}: padding at the end", T::TYPE_NAME);
    }

    #[test]
    fn fields_tile_each_payload_without_padding() {
        check_tiling::<SensorsV1>();
        check_tiling::<CommandsV2>();
        check_tiling::<StatusV3>();
        check_tiling::<InterlockV1>();
        check_tiling::<TelemetryV2>();
    }

    fn check_type_name<T: Payload>() {
        // SAFETY: `type_name` is `unsafe` only because implementors promise a layout; reading it is safe.
        let iox = unsafe { <T as ZeroCopySend>::type_name() };
        assert_eq!(iox, T::TYPE_NAME);
        let version = iox.rsplit_once('V').map(|(_, v)| v).unwrap_or("");
        assert!(
            iox.starts_with("eha::")
                && !version.is_empty()
                && version.bytes().all(|b| b.is_ascii_digit()),
            "{iox}"
        );
    }

    #[test]
    fn iceoryx2_sees_the_versioned_type_names() {
        check_type_name::<SensorsV1>();
        check_type_name::<CommandsV2>();
        check_type_name::<StatusV3>();
        check_type_name::<InterlockV1>();
        check_type_name::<TelemetryV2>();
    }

    /// The rows of PAYLOADS.md's table for `type_name`: (offset, field, type).
    fn documented_rows(doc: &str, type_name: &str) -> Vec<(usize, String, String)> {
        let heading = format!("`{type_name}`");
        let mut rows = Vec::new();
        let mut inside = false;
        for line in doc.lines() {
            if line.starts_with("## ") {
                inside = line.contains(&heading);
                continue;
            }
            if !inside || !line.starts_with('|') {
                continue;
            }
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            if cells.len() < 5 {
                continue;
            }
            let Ok(offset) = cells[0].parse::<usize>() else {
                continue; // header and separator rows
            };
            rows.push((
                offset,
                cells[1].trim_matches('`').to_string(),
                cells[2].trim_matches('`').to_string(),
            ));
        }
        rows
    }

    fn check_doc<T: Payload>(doc: &str) {
        let rows = documented_rows(doc, T::TYPE_NAME);
        let want: Vec<(usize, String, String)> = T::FIELDS
            .iter()
            .map(|f| (f.offset, f.name.to_string(), f.ty.to_string()))
            .collect();
        assert_eq!(rows, want, "PAYLOADS.md table of {}", T::TYPE_NAME);
        let size_line = format!("`{}`: {} bytes", T::TYPE_NAME, size_of::<T>());
        assert!(doc.contains(&size_line), "PAYLOADS.md lacks `{size_line}`");
    }

    #[test]
    fn payloads_md_matches_the_compiled_layout() {
        let doc = include_str!("../../../PAYLOADS.md");
        check_doc::<SensorsV1>(doc);
        check_doc::<CommandsV2>(doc);
        check_doc::<StatusV3>(doc);
        check_doc::<InterlockV1>(doc);
        check_doc::<TelemetryV2>(doc);
        for (m, bits) in [
            (
                "plant_flags",
                &[
                    ("BRIDGE_TRIPPED", plant_flags::BRIDGE_TRIPPED),
                    ("CHOPPER_ON", plant_flags::CHOPPER_ON),
                    ("POSITION_LOST", plant_flags::POSITION_LOST),
                    ("RESOLVER_LOST", plant_flags::RESOLVER_LOST),
                    ("WATCHDOG_TRIPPED", plant_flags::WATCHDOG_TRIPPED),
                    ("SAFE_STATE", plant_flags::SAFE_STATE),
                    ("FAULT_INJECTED", plant_flags::FAULT_INJECTED),
                    ("INTERLOCK_LATCHED", plant_flags::INTERLOCK_LATCHED),
                    ("COMMAND_LATE", plant_flags::COMMAND_LATE),
                    ("STALLED", plant_flags::STALLED),
                    ("WATCHDOG_ARMED", plant_flags::WATCHDOG_ARMED),
                ][..],
            ),
            (
                "command_flags",
                &[
                    ("SAFE_STATE", command_flags::SAFE_STATE),
                    ("SKIPPED_BEFORE", command_flags::SKIPPED_BEFORE),
                    ("INTERLOCK_LATCHED", command_flags::INTERLOCK_LATCHED),
                    ("OUTER_LOOPS_RAN", command_flags::OUTER_LOOPS_RAN),
                ][..],
            ),
        ] {
            for (name, bit) in bits {
                let row = format!("| {} | `{m}::{name}` |", bit.trailing_zeros());
                assert!(doc.contains(&row), "PAYLOADS.md lacks the row `{row}`");
            }
        }
        for r in InterlockReason::ALL {
            let row = format!("| {} | `{}` |", r.as_u32(), r.as_str());
            assert!(
                doc.contains(&row),
                "PAYLOADS.md lacks the reason row `{row}`"
            );
        }
        for s in ProcessState::ALL {
            let row = format!("| {} | `{}` |", s.as_u32(), s.as_str());
            assert!(
                doc.contains(&row),
                "PAYLOADS.md lacks the state row `{row}`"
            );
        }
    }

    #[test]
    fn codes_round_trip_and_unknown_codes_are_none() {
        for s in ProcessState::ALL {
            assert_eq!(ProcessState::from_u32(s.as_u32()), Some(*s));
        }
        for r in InterlockReason::ALL {
            assert_eq!(InterlockReason::from_u32(r.as_u32()), Some(*r));
        }
        for l in InterlockLayer::ALL {
            assert_eq!(InterlockLayer::from_u32(l.as_u32()), Some(*l));
        }
        for c in SupervisorCommand::ALL {
            assert_eq!(SupervisorCommand::from_u32(c.as_u32()), Some(*c));
        }
        assert_eq!(ProcessState::from_u32(0), None);
        assert_eq!(ProcessState::from_u32(7), None);
        assert_eq!(InterlockReason::from_u32(0), None);
        assert_eq!(ProcessRole::from_u32(3), None);
        assert_eq!(SupervisorCommand::from_u32(3), None);
    }

    #[test]
    fn booleans_fail_safe_on_foreign_values() {
        let mut c = CommandsV2 {
            mode_valve_cmd: 1,
            drive_enable: 1,
            ..Default::default()
        };
        assert!(c.mode_valve_active() && c.drive_enabled());
        c.mode_valve_cmd = 2;
        c.drive_enable = u32::MAX;
        assert!(!c.mode_valve_active() && !c.drive_enabled());
        let mut i = InterlockV1::default();
        assert!(!i.is_latched());
        i.latched = 1;
        assert!(i.is_latched());
    }
}
