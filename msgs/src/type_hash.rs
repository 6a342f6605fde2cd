//! REP 2011 type descriptions and their `RIHS01_…` hashes, computed from the `.msg` text exactly as
//! rosidl does (rosidl_generator_type_description, Jazzy):
//!
//! - A type's *individual* description is its name and its fields (not its constants), each with
//!   a `FieldType` id of `type_description_interfaces/msg/FieldType`, a capacity (array size or
//!   sequence bound), a string capacity (`string<=N`) and, for a message field, the nested type's
//!   name. `.msg` types map as rosidl_adapter maps them to IDL (`char` is `uint8`, `byte` is
//!   octet); a message with no fields gets rosidl's `uint8 structure_needs_at_least_one_member`.
//! - The *full* description is the individual one plus the individual descriptions of every type
//!   it references, directly or not, sorted by name.
//! - The hash is `RIHS01_` and the sha256 of that description as Python's
//!   `json.dumps(..., separators=(', ', ': '))` writes it, with every `default_value` removed.
//!
//! A service `pkg/srv/S` is the type with fields `request_message`, `response_message` and
//! `event_message`, where `S_Event` is `service_msgs/ServiceEventInfo info`, `S_Request[<=1]
//! request`, `S_Response[<=1] response`; an action `pkg/action/A` has `goal`, `result`,
//! `feedback`, `send_goal_service` (`A_SendGoal`), `get_result_service` (`A_GetResult`) and
//! `feedback_message` (`A_FeedbackMessage`), as rosidl_parser derives them. [`type_hash`] knows
//! all of those for the services and actions of this crate.
use crate::schema::{parse_msg, ArrayKind};
use crate::TypeInfo;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;
use std::sync::OnceLock;

pub const RIHS01_PREFIX: &str = "RIHS01_";

/// `FieldType` ids (type_description_interfaces/msg/FieldType) of the value types; an array adds
/// [`ARRAY_OFFSET`], a bounded sequence [`BOUNDED_SEQUENCE_OFFSET`], an unbounded one
/// [`UNBOUNDED_SEQUENCE_OFFSET`].
pub mod field_type {
    pub const NESTED_TYPE: u8 = 1;
    pub const INT8: u8 = 2;
    pub const UINT8: u8 = 3;
    pub const INT16: u8 = 4;
    pub const UINT16: u8 = 5;
    pub const INT32: u8 = 6;
    pub const UINT32: u8 = 7;
    pub const INT64: u8 = 8;
    pub const UINT64: u8 = 9;
    pub const FLOAT: u8 = 10;
    pub const DOUBLE: u8 = 11;
    pub const BOOLEAN: u8 = 15;
    pub const BYTE: u8 = 16;
    pub const STRING: u8 = 17;
    pub const WSTRING: u8 = 18;
    pub const BOUNDED_STRING: u8 = 21;
    pub const BOUNDED_WSTRING: u8 = 22;
    pub const ARRAY_OFFSET: u8 = 48;
    pub const BOUNDED_SEQUENCE_OFFSET: u8 = 96;
    pub const UNBOUNDED_SEQUENCE_OFFSET: u8 = 144;
}

/// type_description_interfaces/msg/FieldType.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldType {
    pub type_id: u8,
    pub capacity: u64,
    pub string_capacity: u64,
    pub nested_type_name: String,
}

/// type_description_interfaces/msg/Field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub field_type: FieldType,
    /// The default as rosidl writes it into the `.json` files (Python's `str` of the value); it
    /// is not part of the hash.
    pub default_value: String,
}

/// type_description_interfaces/msg/IndividualTypeDescription.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndividualTypeDescription {
    pub type_name: String,
    pub fields: Vec<Field>,
}

/// type_description_interfaces/msg/TypeDescription: a type and every type it references.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeDescription {
    pub type_description: IndividualTypeDescription,
    /// Sorted by type name.
    pub referenced_type_descriptions: Vec<IndividualTypeDescription>,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{type_name}: {message}")]
pub struct TypeHashError {
    pub type_name: String,
    pub message: String,
}

fn error(type_name: &str, message: impl Into<String>) -> TypeHashError {
    TypeHashError {
        type_name: type_name.to_string(),
        message: message.into(),
    }
}

/// `(FieldType id, string capacity)` of a primitive `.msg` type; `None` for a message type.
fn primitive(base: &str) -> Option<(u8, u64)> {
    use field_type::*;
    let id = match base {
        "bool" => BOOLEAN,
        "byte" => BYTE,
        "char" | "uint8" => UINT8,
        "int8" => INT8,
        "int16" => INT16,
        "uint16" => UINT16,
        "int32" => INT32,
        "uint32" => UINT32,
        "int64" => INT64,
        "uint64" => UINT64,
        "float32" => FLOAT,
        "float64" => DOUBLE,
        "string" => STRING,
        "wstring" => WSTRING,
        _ => {
            let (id, bound) = if let Some(n) = base.strip_prefix("string<=") {
                (BOUNDED_STRING, n)
            } else if let Some(n) = base.strip_prefix("wstring<=") {
                (BOUNDED_WSTRING, n)
            } else {
                return None;
            };
            return Some((id, bound.parse().ok()?));
        }
    };
    Some((id, 0))
}

/// The field type of a `.msg` field: `base` is a primitive or a full `pkg/msg/T` name.
fn field_type(type_name: &str, base: &str, array: &ArrayKind) -> Result<FieldType, TypeHashError> {
    use field_type::*;
    let (value_id, string_capacity, nested_type_name) = match primitive(base) {
        Some((id, cap)) => (id, cap, String::new()),
        None if base.split('/').count() == 3 => (NESTED_TYPE, 0, base.to_string()),
        None => return Err(error(type_name, format!("unknown field type `{base}`"))),
    };
    let (offset, capacity) = match array {
        ArrayKind::Scalar => (0, 0),
        ArrayKind::Fixed(n) => (ARRAY_OFFSET, *n as u64),
        ArrayKind::Bounded(n) => (BOUNDED_SEQUENCE_OFFSET, *n as u64),
        ArrayKind::Unbounded => (UNBOUNDED_SEQUENCE_OFFSET, 0),
    };
    Ok(FieldType {
        type_id: value_id + offset,
        capacity,
        string_capacity,
        nested_type_name,
    })
}

/// Python's `repr` of a float, which is what rosidl's `str(default)` gives.
fn python_float_repr(v: f64) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return if v.is_sign_negative() {
            "-0.0".into()
        } else {
            "0.0".into()
        };
    }
    // Shortest round-trip digits, as Python's repr uses too.
    let sci = format!("{:e}", v.abs());
    let (mantissa, exp) = sci.split_once('e').expect("{:e} has an exponent");
    let exp: i32 = exp.parse().expect("exponent is an integer");
    let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
    let body = if (-4..16).contains(&exp) {
        if exp >= 0 {
            let int_len = exp as usize + 1;
            if digits.len() > int_len {
                format!("{}.{}", &digits[..int_len], &digits[int_len..])
            } else {
                format!("{digits}{}.0", "0".repeat(int_len - digits.len()))
            }
        } else {
            format!("0.{}{digits}", "0".repeat((-exp - 1) as usize))
        }
    } else {
        let m = if digits.len() > 1 {
            format!("{}.{}", &digits[..1], &digits[1..])
        } else {
            digits
        };
        format!("{m}e{}{:02}", if exp < 0 { '-' } else { '+' }, exp.abs())
    };
    if v < 0.0 {
        format!("-{body}")
    } else {
        body
    }
}

/// One scalar default value as Python's `str` (or, inside a tuple, `repr`) of what rosidl parses.
fn scalar_default(base: &str, raw: &str, in_tuple: bool) -> String {
    let raw = raw.trim();
    match base {
        "float32" | "float64" => raw
            .parse::<f64>()
            .map(python_float_repr)
            .unwrap_or_else(|_| raw.to_string()),
        "bool" => match raw.to_ascii_lowercase().as_str() {
            "true" | "1" => "True".into(),
            "false" | "0" => "False".into(),
            _ => raw.to_string(),
        },
        b if b.starts_with("string") || b.starts_with("wstring") => {
            let unquoted = ['"', '\'']
                .iter()
                .find_map(|q| raw.strip_prefix(*q).and_then(|r| r.strip_suffix(*q)))
                .unwrap_or(raw)
                .to_string();
            if in_tuple {
                format!("'{}'", unquoted.replace('\\', "\\\\").replace('\'', "\\'"))
            } else {
                unquoted
            }
        }
        _ => raw
            .parse::<i128>()
            .map(|v| v.to_string())
            .unwrap_or_else(|_| raw.to_string()),
    }
}

/// A `.msg` default as rosidl writes it into `default_value` (an array default is a tuple's repr).
fn default_value(base: &str, array: &ArrayKind, raw: Option<&str>) -> String {
    let Some(raw) = raw else { return String::new() };
    if *array == ArrayKind::Scalar {
        return scalar_default(base, raw, false);
    }
    let inner = raw.trim().trim_start_matches('[').trim_end_matches(']');
    let items: Vec<String> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| scalar_default(base, s, true))
        .collect();
    match items.len() {
        1 => format!("({},)", items[0]),
        _ => format!("({})", items.join(", ")),
    }
}

/// The individual description of one message type, from its `.msg` text.
pub fn individual(info: &TypeInfo) -> Result<IndividualTypeDescription, TypeHashError> {
    let package = info.name.split('/').next().unwrap_or("");
    let spec = parse_msg(info.definition, package).map_err(|e| error(info.name, e.to_string()))?;
    let mut fields = Vec::with_capacity(spec.fields.len().max(1));
    for f in &spec.fields {
        fields.push(Field {
            name: f.name.clone(),
            field_type: field_type(info.name, &f.base_type, &f.array)?,
            default_value: default_value(&f.base_type, &f.array, f.default.as_deref()),
        });
    }
    if fields.is_empty() {
        // rosidl_adapter gives an empty message this member, and it is hashed like any other.
        fields.push(plain(
            "structure_needs_at_least_one_member",
            field_type::UINT8,
        ));
    }
    Ok(IndividualTypeDescription {
        type_name: info.name.to_string(),
        fields,
    })
}

fn plain(name: &str, type_id: u8) -> Field {
    Field {
        name: name.into(),
        field_type: FieldType {
            type_id,
            capacity: 0,
            string_capacity: 0,
            nested_type_name: String::new(),
        },
        default_value: String::new(),
    }
}

fn nested(name: &str, type_name: &str) -> Field {
    Field {
        name: name.into(),
        field_type: FieldType {
            type_id: field_type::NESTED_TYPE,
            capacity: 0,
            string_capacity: 0,
            nested_type_name: type_name.into(),
        },
        default_value: String::new(),
    }
}

fn insert(
    map: &mut BTreeMap<String, IndividualTypeDescription>,
    type_name: String,
    fields: Vec<Field>,
) {
    map.insert(
        type_name.clone(),
        IndividualTypeDescription { type_name, fields },
    );
}

/// The service type `service` and its `_Event`; its `_Request` and `_Response` are given.
fn add_service(map: &mut BTreeMap<String, IndividualTypeDescription>, service: &str) {
    let (request, response, event) = (
        format!("{service}_Request"),
        format!("{service}_Response"),
        format!("{service}_Event"),
    );
    let bounded_one = |name: &str, t: &str| {
        let mut f = nested(name, t);
        f.field_type.type_id += field_type::BOUNDED_SEQUENCE_OFFSET;
        f.field_type.capacity = 1;
        f
    };
    insert(
        map,
        event.clone(),
        vec![
            nested("info", "service_msgs/msg/ServiceEventInfo"),
            bounded_one("request", &request),
            bounded_one("response", &response),
        ],
    );
    insert(
        map,
        service.to_string(),
        vec![
            nested("request_message", &request),
            nested("response_message", &response),
            nested("event_message", &event),
        ],
    );
}

/// The action type `action` and everything rosidl derives from its `_Goal`, `_Result`, `_Feedback`.
fn add_action(map: &mut BTreeMap<String, IndividualTypeDescription>, action: &str) {
    const UUID: &str = "unique_identifier_msgs/msg/UUID";
    let part = |suffix: &str| format!("{action}{suffix}");
    insert(
        map,
        part("_SendGoal_Request"),
        vec![nested("goal_id", UUID), nested("goal", &part("_Goal"))],
    );
    insert(
        map,
        part("_SendGoal_Response"),
        vec![
            plain("accepted", field_type::BOOLEAN),
            nested("stamp", "builtin_interfaces/msg/Time"),
        ],
    );
    add_service(map, &part("_SendGoal"));
    insert(
        map,
        part("_GetResult_Request"),
        vec![nested("goal_id", UUID)],
    );
    insert(
        map,
        part("_GetResult_Response"),
        vec![
            plain("status", field_type::INT8),
            nested("result", &part("_Result")),
        ],
    );
    add_service(map, &part("_GetResult"));
    insert(
        map,
        part("_FeedbackMessage"),
        vec![
            nested("goal_id", UUID),
            nested("feedback", &part("_Feedback")),
        ],
    );
    insert(
        map,
        action.to_string(),
        vec![
            nested("goal", &part("_Goal")),
            nested("result", &part("_Result")),
            nested("feedback", &part("_Feedback")),
            nested("send_goal_service", &part("_SendGoal")),
            nested("get_result_service", &part("_GetResult")),
            nested("feedback_message", &part("_FeedbackMessage")),
        ],
    );
}

/// The full description of `type_name` from individual descriptions (rosidl's
/// `extract_full_type_description`).
pub fn full_description(
    type_name: &str,
    known: &BTreeMap<String, IndividualTypeDescription>,
) -> Result<TypeDescription, TypeHashError> {
    let top = known
        .get(type_name)
        .ok_or_else(|| error(type_name, "no description of this type"))?;
    let mut referenced = BTreeSet::new();
    let mut queue: Vec<&str> = top
        .fields
        .iter()
        .map(|f| f.field_type.nested_type_name.as_str())
        .filter(|n| !n.is_empty())
        .collect();
    while let Some(name) = queue.pop() {
        if !referenced.insert(name) {
            continue;
        }
        let t = known.get(name).ok_or_else(|| {
            error(
                type_name,
                format!("references {name}, which has no description here"),
            )
        })?;
        queue.extend(
            t.fields
                .iter()
                .map(|f| f.field_type.nested_type_name.as_str())
                .filter(|n| !n.is_empty()),
        );
    }
    Ok(TypeDescription {
        type_description: top.clone(),
        referenced_type_descriptions: referenced.into_iter().map(|n| known[n].clone()).collect(),
    })
}

fn collect(
    info: &TypeInfo,
    map: &mut BTreeMap<String, IndividualTypeDescription>,
) -> Result<(), TypeHashError> {
    if map.contains_key(info.name) {
        return Ok(());
    }
    map.insert(info.name.to_string(), individual(info)?);
    for dep in (info.dependencies)() {
        collect(&dep, map)?;
    }
    Ok(())
}

/// The full description of a message type, from its text and its dependencies' texts.
pub fn describe(info: &TypeInfo) -> Result<TypeDescription, TypeHashError> {
    let mut map = BTreeMap::new();
    collect(info, &mut map)?;
    full_description(info.name, &map)
}

/// The individual descriptions of every type this crate knows: each message type, and each
/// service and action with the types rosidl derives for it (found as `pkg/srv/S_Request` +
/// `S_Response`, and `pkg/action/A_Goal` + `A_Result` + `A_Feedback`).
pub fn known_descriptions() -> &'static BTreeMap<String, IndividualTypeDescription> {
    static KNOWN: OnceLock<BTreeMap<String, IndividualTypeDescription>> = OnceLock::new();
    KNOWN.get_or_init(|| {
        let mut map = BTreeMap::new();
        for info in crate::all_types() {
            map.insert(
                info.name.to_string(),
                individual(&info).unwrap_or_else(|e| panic!("{e}")),
            );
        }
        let names: Vec<String> = map.keys().cloned().collect();
        for name in &names {
            if let Some(service) = name
                .strip_suffix("_Request")
                .filter(|s| s.contains("/srv/"))
            {
                if map.contains_key(&format!("{service}_Response")) {
                    add_service(&mut map, service);
                }
            }
            if let Some(action) = name
                .strip_suffix("_Goal")
                .filter(|s| s.contains("/action/"))
            {
                if map.contains_key(&format!("{action}_Result"))
                    && map.contains_key(&format!("{action}_Feedback"))
                {
                    add_action(&mut map, action);
                }
            }
        }
        map
    })
}

/// The full description of a type this crate knows (see [`known_descriptions`]), by its full
/// name (`pkg/msg/T`, `pkg/srv/S`, `pkg/srv/S_Event`, `pkg/action/A_SendGoal_Request`, ...).
pub fn type_description(type_name: &str) -> Option<TypeDescription> {
    full_description(type_name, known_descriptions()).ok()
}

/// `type name -> RIHS01_…` for every type this crate knows.
pub fn all_type_hashes() -> &'static BTreeMap<String, String> {
    static HASHES: OnceLock<BTreeMap<String, String>> = OnceLock::new();
    HASHES.get_or_init(|| {
        let known = known_descriptions();
        known
            .keys()
            .filter_map(|name| Some((name.clone(), full_description(name, known).ok()?.hash())))
            .collect()
    })
}

/// The `RIHS01_…` hash of a type this crate knows; `None` for any other type. `pkg/T` is taken
/// as `pkg/msg/T`.
pub fn type_hash(type_name: &str) -> Option<&'static str> {
    let name = crate::schema::normalize_type_name(type_name, "");
    all_type_hashes().get(&name).map(String::as_str)
}

/// A JSON string as Python's `json.dumps(ensure_ascii=True)` writes it.
fn json_string(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7f => {
                let mut buf = [0u16; 2];
                for unit in c.encode_utf16(&mut buf) {
                    let _ = write!(out, "\\u{unit:04x}");
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

impl IndividualTypeDescription {
    fn write_json(&self, out: &mut String, defaults: bool) {
        out.push_str("{\"type_name\": ");
        json_string(out, &self.type_name);
        out.push_str(", \"fields\": [");
        for (i, f) in self.fields.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            out.push_str("{\"name\": ");
            json_string(out, &f.name);
            let t = &f.field_type;
            let _ = write!(out, ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ", t.type_id, t.capacity, t.string_capacity);
            json_string(out, &t.nested_type_name);
            out.push('}');
            if defaults {
                out.push_str(", \"default_value\": ");
                json_string(out, &f.default_value);
            }
            out.push('}');
        }
        out.push_str("]}");
    }
}

impl TypeDescription {
    /// The description as JSON, in rosidl's key order and `json.dumps` layout; `defaults` adds
    /// each field's `default_value` (the `.json` files have it, the hashed text has not).
    pub fn to_json(&self, defaults: bool) -> String {
        let mut out = String::from("{\"type_description\": ");
        self.type_description.write_json(&mut out, defaults);
        out.push_str(", \"referenced_type_descriptions\": [");
        for (i, t) in self.referenced_type_descriptions.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            t.write_json(&mut out, defaults);
        }
        out.push_str("]}");
        out
    }

    /// The `.json` file rosidl_generator_type_description writes for this type: the description
    /// (with default values) as `type_description_msg`, and `type_hashes` for it and each
    /// referenced type, in that order.
    pub fn rosidl_json(&self) -> String {
        let known: BTreeMap<String, IndividualTypeDescription> =
            std::iter::once(&self.type_description)
                .chain(&self.referenced_type_descriptions)
                .map(|t| (t.type_name.clone(), t.clone()))
                .collect();
        let mut out = String::from("{\"type_description_msg\": ");
        out.push_str(&self.to_json(true));
        out.push_str(", \"type_hashes\": [");
        for (i, t) in std::iter::once(&self.type_description)
            .chain(&self.referenced_type_descriptions)
            .enumerate()
        {
            if i > 0 {
                out.push_str(", ");
            }
            let hash = full_description(&t.type_name, &known)
                .expect("a description holds what its types reference")
                .hash();
            out.push_str("{\"type_name\": ");
            json_string(&mut out, &t.type_name);
            out.push_str(", \"hash_string\": ");
            json_string(&mut out, &hash);
            out.push('}');
        }
        out.push_str("]}");
        out
    }

    /// `RIHS01_` and the sha256 (hex) of the description without default values.
    pub fn hash(&self) -> String {
        let digest = Sha256::digest(self.to_json(false).as_bytes());
        let mut out = String::from(RIHS01_PREFIX);
        for b in digest.iter() {
            let _ = write!(out, "{b:02x}");
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_print_as_python_repr() {
        for (v, s) in [
            (1.0, "1.0"),
            (0.0, "0.0"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (1e16, "1e+16"),
            (1234.5, "1234.5"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (123456789012345.0, "123456789012345.0"),
            (1.5e-7, "1.5e-07"),
        ] {
            assert_eq!(python_float_repr(v), s, "{v}");
        }
    }

    #[test]
    fn json_strings_escape_as_python_ensure_ascii() {
        let mut s = String::new();
        json_string(&mut s, "a\"b\\c\nd\u{1}é😀");
        assert_eq!(s, r#""a\"b\\c\nd\u0001\u00e9\ud83d\ude00""#);
    }

    #[test]
    fn field_types_follow_field_type_msg() {
        let t = |base: &str, a: ArrayKind| field_type("x/msg/X", base, &a).unwrap();
        assert_eq!(t("float64", ArrayKind::Scalar).type_id, 11);
        assert_eq!(
            t("char", ArrayKind::Fixed(16)),
            FieldType {
                type_id: 51,
                capacity: 16,
                string_capacity: 0,
                nested_type_name: String::new()
            }
        );
        assert_eq!(
            t("string<=10", ArrayKind::Bounded(3)),
            FieldType {
                type_id: 117,
                capacity: 3,
                string_capacity: 10,
                nested_type_name: String::new()
            }
        );
        assert_eq!(
            t("geometry_msgs/msg/Pose2D", ArrayKind::Unbounded).type_id,
            145
        );
        assert_eq!(t("byte", ArrayKind::Scalar).type_id, 16);
        assert!(field_type("x/msg/X", "Pose2D", &ArrayKind::Scalar).is_err());
    }
}
