//! `.msg` text: a small parser (fields, constants, defaults) and the `ros2msg` schema layout that
//! rosbag2 writes into MCAP: the type's own text, then every dependency once, each after a line of
//! 80 `=` and `MSG: pkg/msg/T`.
use crate::TypeInfo;

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// Array-ness of a field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ArrayKind {
    Scalar,
    Unbounded,
    Bounded(usize),
    Fixed(usize),
}

/// One field line of a `.msg` file.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// A primitive (`float64`, `string`, ...) or a full message name `pkg/msg/T`.
    pub base_type: String,
    pub array: ArrayKind,
    pub name: String,
    pub default: Option<String>,
}

/// One constant line (`uint8 NAME=1`).
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    pub base_type: String,
    pub name: String,
    pub value: String,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct MsgSpec {
    pub fields: Vec<Field>,
    pub constants: Vec<Constant>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct ParseError {
    pub line: usize,
    pub message: String,
}

/// `Pose` in package `geometry_msgs` -> `geometry_msgs/msg/Pose`; `std_msgs/Header` ->
/// `std_msgs/msg/Header`; primitives unchanged.
pub fn normalize_type_name(t: &str, package: &str) -> String {
    let t = t.trim();
    if PRIMITIVES.contains(&t) || t.starts_with("string<=") || t.starts_with("wstring<=") {
        return t.to_string();
    }
    let parts: Vec<&str> = t.split('/').collect();
    match parts.as_slice() {
        [name] if *name == "Header" => "std_msgs/msg/Header".to_string(),
        [name] => format!("{package}/msg/{name}"),
        [pkg, name] => format!("{pkg}/msg/{name}"),
        _ => t.to_string(),
    }
}

fn split_array(t: &str) -> Result<(&str, ArrayKind), String> {
    let Some(open) = t.find('[') else {
        return Ok((t, ArrayKind::Scalar));
    };
    let inner = t[open + 1..]
        .strip_suffix(']')
        .ok_or_else(|| format!("bad array type `{t}`"))?;
    let kind = if inner.is_empty() {
        ArrayKind::Unbounded
    } else if let Some(n) = inner.strip_prefix("<=") {
        ArrayKind::Bounded(n.parse().map_err(|_| format!("bad array bound `{t}`"))?)
    } else {
        ArrayKind::Fixed(inner.parse().map_err(|_| format!("bad array size `{t}`"))?)
    };
    Ok((&t[..open], kind))
}

/// Parses `.msg` text (one section of a `.srv`/`.action`) of a type in `package`.
pub fn parse_msg(text: &str, package: &str) -> Result<MsgSpec, ParseError> {
    let mut spec = MsgSpec::default();
    for (i, raw) in text.lines().enumerate() {
        let err = |message: String| ParseError {
            line: i + 1,
            message,
        };
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if line == "---" {
            return Err(err("unexpected section separator `---`".into()));
        }
        let (ty, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| err(format!("expected `type name`: `{line}`")))?;
        let rest = rest.trim();
        let (base, array) = split_array(ty).map_err(err)?;
        let base_type = normalize_type_name(base, package);
        if let Some((name, value)) = rest.split_once('=') {
            spec.constants.push(Constant {
                base_type,
                name: name.trim().to_string(),
                value: value.trim().to_string(),
            });
            continue;
        }
        let mut words = rest.splitn(2, char::is_whitespace);
        let name = words.next().unwrap_or("").to_string();
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(err(format!("bad field name `{name}`")));
        }
        let default = words
            .next()
            .map(|d| d.trim().to_string())
            .filter(|d| !d.is_empty());
        spec.fields.push(Field {
            base_type,
            array,
            name,
            default,
        });
    }
    Ok(spec)
}

/// The complete `ros2msg` schema text of a type.
pub fn schema_text(info: &TypeInfo) -> String {
    let mut out = String::from(info.definition.trim_end());
    out.push('\n');
    let mut seen = vec![info.name];
    let mut stack: Vec<TypeInfo> = (info.dependencies)();
    stack.reverse();
    while let Some(dep) = stack.pop() {
        if seen.contains(&dep.name) {
            continue;
        }
        seen.push(dep.name);
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(dep.name);
        out.push('\n');
        out.push_str(dep.definition.trim_end());
        out.push('\n');
        let mut children = (dep.dependencies)();
        children.reverse();
        stack.extend(children);
    }
    out
}

/// Splits a `ros2msg` schema back into `(type name, text)` pairs; the first is the top type.
pub fn split_schema<'a>(top: &'a str, schema: &'a str) -> Vec<(&'a str, &'a str)> {
    let sep = "=".repeat(80);
    let mut out = Vec::new();
    for (i, part) in schema.split(&format!("{sep}\n")).enumerate() {
        if i == 0 {
            out.push((top, part));
        } else if let Some(rest) = part.strip_prefix("MSG: ") {
            let (name, text) = rest.split_once('\n').unwrap_or((rest, ""));
            out.push((name.trim(), text));
        }
    }
    out
}
