//! `nerfpush_msgs`: the graph's ROS 2 interface types as serde structs.
//!
//! This crate owns the Rust side of the `nerfpush_msgs` interface package (the `.msg`, `.srv` and
//! `.action` files beside it, which colcon builds for rclpy users) and of every standard message the
//! graph publishes. Each type knows its ROS type name and its `.msg` text, so bags can carry complete
//! `ros2msg` schemas ([`schema_text`]) and a test can check the structs against the files.
//! [`cdr`] turns values into the bytes that go on the wire and into bags; [`type_hash`] computes
//! each type's REP 2011 type description and `RIHS01_…` hash from the same text, as rosidl does.

pub mod cdr;
pub mod schema;
pub mod type_hash;
mod types;

pub use types::*;

use serde::{de::DeserializeOwned, Serialize};
use std::fmt::Debug;

/// A field whose value a nerfpush node refuses (a NaN or infinite number).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}` is {value}, expected a finite number")]
pub struct InvalidField {
    pub field: String,
    pub value: f64,
}

/// Checks that every floating-point field of a message is finite.
pub trait Validate {
    fn validate_at(&self, path: &mut String) -> Result<(), InvalidField>;

    /// Sets every NaN or infinite number to 0 (to echo a refused message back without them).
    fn zero_non_finite(&mut self);

    fn validate(&self) -> Result<(), InvalidField> {
        self.validate_at(&mut String::new())
    }

    #[doc(hidden)]
    fn validate_field(&self, path: &mut String, name: &str) -> Result<(), InvalidField> {
        let len = path.len();
        if !path.is_empty() && !name.starts_with('[') {
            path.push('.');
        }
        path.push_str(name);
        let r = self.validate_at(path);
        path.truncate(len);
        r
    }
}

/// The elements of a sequence or array, each at `path[i]`. The index is written into the path
/// only for an element that fails: a valid batch of thousands (`/dynamics/predict`'s) formats
/// and allocates nothing.
fn validate_elements<T: Validate>(items: &[T], path: &mut String) -> Result<(), InvalidField> {
    for (i, v) in items.iter().enumerate() {
        if v.validate_at(path).is_err() {
            return v.validate_field(path, &format!("[{i}]"));
        }
    }
    Ok(())
}

macro_rules! finite {
    ($($t:ty),*) => {$(
        impl Validate for $t {
            fn validate_at(&self, path: &mut String) -> Result<(), InvalidField> {
                if self.is_finite() { Ok(()) } else { Err(InvalidField { field: path.clone(), value: *self as f64 }) }
            }

            fn zero_non_finite(&mut self) {
                if !self.is_finite() {
                    *self = 0.0;
                }
            }
        }
    )*};
}
finite!(f32, f64);

macro_rules! always_valid {
    ($($t:ty),*) => {$(
        impl Validate for $t {
            fn validate_at(&self, _path: &mut String) -> Result<(), InvalidField> { Ok(()) }

            fn zero_non_finite(&mut self) {}
        }
    )*};
}
always_valid!(bool, u8, i8, u16, i16, u32, i32, u64, i64, String);

impl<T: Validate, const N: usize> Validate for [T; N] {
    fn validate_at(&self, path: &mut String) -> Result<(), InvalidField> {
        validate_elements(self, path)
    }

    fn zero_non_finite(&mut self) {
        for v in self.iter_mut() {
            v.zero_non_finite();
        }
    }
}

impl<T: Validate> Validate for Vec<T> {
    fn validate_at(&self, path: &mut String) -> Result<(), InvalidField> {
        validate_elements(self, path)
    }

    fn zero_non_finite(&mut self) {
        for v in self.iter_mut() {
            v.zero_non_finite();
        }
    }
}

/// Static description of one message type: what bags and the drift test need.
#[derive(Clone, Copy)]
pub struct TypeInfo {
    /// ROS type name, `pkg/msg/T` (or `pkg/srv/T_Request`, `pkg/action/T_Goal`).
    pub name: &'static str,
    /// The type's own `.msg` text (for a service or action part, its section of the file).
    pub definition: &'static str,
    /// `(field name, Rust type as written)`, in declaration order.
    pub fields: &'static [(&'static str, &'static str)],
    /// The message types its fields use directly.
    pub dependencies: fn() -> Vec<TypeInfo>,
}

impl TypeInfo {
    /// The type's REP 2011 type description: its own fields and every type they reference.
    pub fn type_description(&self) -> Result<type_hash::TypeDescription, type_hash::TypeHashError> {
        type_hash::describe(self)
    }

    /// `RIHS01_<sha256 hex>`, the type hash rosidl computes for this type.
    pub fn type_hash(&self) -> Result<String, type_hash::TypeHashError> {
        Ok(self.type_description()?.hash())
    }
}

impl Debug for TypeInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TypeInfo")
            .field("name", &self.name)
            .finish()
    }
}

/// A ROS 2 message type.
pub trait RosMessage:
    Serialize
    + DeserializeOwned
    + Clone
    + Debug
    + PartialEq
    + Default
    + Validate
    + Send
    + Sync
    + 'static
{
    /// `pkg/msg/T`.
    const TYPE_NAME: &'static str;

    fn type_info() -> TypeInfo;

    /// The complete `ros2msg` schema: own text, then each dependency after a line of 80 `=`.
    fn schema_text() -> String {
        schema::schema_text(&Self::type_info())
    }

    /// The REP 2011 type hash, `RIHS01_…`, as rosidl computes it from the `.msg` text.
    fn type_hash() -> String {
        Self::type_info()
            .type_hash()
            .unwrap_or_else(|e| panic!("{}: {e}", Self::TYPE_NAME))
    }

    /// `(package, name)` as ros2-client's `MessageTypeName::new` takes them (`msg` types only).
    fn package_and_name() -> (&'static str, &'static str) {
        let (pkg, rest) = Self::TYPE_NAME
            .split_once('/')
            .expect("type name has a package");
        let (_, name) = rest
            .split_once('/')
            .expect("type name has an interface kind");
        (pkg, name)
    }
}

/// Every message type this crate defines, standard ones included.
pub fn all_types() -> Vec<TypeInfo> {
    types::registry()
}

/// Looks a type up by its ROS name (`pkg/msg/T`; `pkg/T` is accepted too).
pub fn lookup(type_name: &str) -> Option<TypeInfo> {
    let full = schema::normalize_type_name(type_name, "");
    all_types()
        .into_iter()
        .chain(types::derived_types())
        .find(|t| t.name == full)
}

/// Splits `include_str!` text of a `.srv`/`.action` file into its `---` sections.
#[doc(hidden)]
pub fn section(text: &'static str, index: usize) -> &'static str {
    let mut start = 0;
    let mut found = 0;
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if line.trim_end() == "---" {
            if found == index {
                return &text[start..offset];
            }
            found += 1;
            start = offset + line.len();
        }
        offset += line.len();
    }
    assert_eq!(
        found, index,
        "interface file has fewer sections than asked for"
    );
    &text[start..]
}

/// Defines a message struct with its ROS name, `.msg` file (relative to this crate) and
/// dependencies; fields may carry a default value as in the `.msg` file.
#[macro_export]
#[doc(hidden)]
macro_rules! ros_message {
    (
        $(#[$meta:meta])*
        $name:ident = $ros:literal, $file:literal $([$section:literal])?, deps [$($dep:ty),* $(,)?]
        { $($(#[$fmeta:meta])* $field:ident : $fty:ty $(= $def:expr)?),* $(,)? }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $($(#[$fmeta])* pub $field: $fty,)*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $crate::ros_message!(@default $($def)?),)* }
            }
        }

        impl $crate::Validate for $name {
            #[allow(unused_variables)]
            fn validate_at(&self, path: &mut String) -> Result<(), $crate::InvalidField> {
                $( $crate::Validate::validate_field(&self.$field, path, stringify!($field))?; )*
                Ok(())
            }

            fn zero_non_finite(&mut self) {
                $( $crate::Validate::zero_non_finite(&mut self.$field); )*
            }
        }

        impl $crate::RosMessage for $name {
            const TYPE_NAME: &'static str = $ros;

            fn type_info() -> $crate::TypeInfo {
                const TEXT: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/", $file));
                $crate::TypeInfo {
                    name: $ros,
                    definition: $crate::ros_message!(@section TEXT $($section)?),
                    fields: &[$((stringify!($field), stringify!($fty))),*],
                    dependencies: || vec![$(<$dep as $crate::RosMessage>::type_info()),*],
                }
            }
        }

        impl ros2_client::Message for $name {}
    };
    (@default) => { Default::default() };
    (@default $e:expr) => { $e };
    (@section $text:ident) => { $text };
    (@section $text:ident $s:literal) => { $crate::section($text, $s) };
}
