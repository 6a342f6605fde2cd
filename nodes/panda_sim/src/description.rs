//! The robot description as `/robot_description` carries it: the URDF's text with every mesh
//! filename an absolute `file://` URI of a file on this machine. The URDF as shipped names its
//! meshes `package://example-robot-data/...`, which RViz and Foxglove resolve only through a ROS
//! install that has that package (the ament index); this graph runs without one, so a viewer
//! would draw the Panda without its meshes.
use std::path::{Path, PathBuf};

/// The ROS package the Panda's URDF names its meshes by; `nerfpush assets` lays its share
/// directory out in the data directory (`<data>/robots/panda_description/...`).
pub const PANDA_PACKAGE: &str = "example-robot-data";

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DescriptionError {
    #[error("mesh {uri}: package {package} is none of those this node has ({known})")]
    UnknownPackage {
        uri: String,
        package: String,
        known: String,
    },
    #[error("mesh {uri} is {}, which is not a file here", path.display())]
    Missing { uri: String, path: PathBuf },
    #[error("mesh {0}: only package://, file:// and paths resolve")]
    Scheme(String),
    #[error("a <mesh> element at byte {0} is cut off or has no filename")]
    Malformed(usize),
    #[error("reading {}: {message}", path.display())]
    Read { path: PathBuf, message: String },
}

/// The Panda's URDF in `data`, as `/robot_description` publishes it.
pub fn panda_description(data: &Path) -> Result<String, DescriptionError> {
    let path = data.join("robots/panda_description/urdf/panda.urdf");
    let urdf = std::fs::read_to_string(&path).map_err(|e| DescriptionError::Read {
        path: path.clone(),
        message: e.to_string(),
    })?;
    with_file_uris(
        &urdf,
        path.parent().unwrap_or(data),
        &[(PANDA_PACKAGE, data)],
    )
}

/// Byte ranges of every `<mesh filename="...">` value in `urdf`, in order.
fn mesh_filename_spans(urdf: &str) -> Result<Vec<(usize, usize)>, DescriptionError> {
    let mut spans = Vec::new();
    let mut from = 0;
    while let Some(i) = urdf[from..].find("<mesh") {
        let start = from + i;
        from = start + "<mesh".len();
        // `<meshes>` or the like is another element.
        if !urdf[from..].starts_with(|c: char| c.is_whitespace() || c == '/' || c == '>') {
            continue;
        }
        let end = urdf[from..]
            .find('>')
            .map(|e| from + e)
            .ok_or(DescriptionError::Malformed(start))?;
        let tag = &urdf[from..end];
        let mut search = 0;
        let span = loop {
            let Some(k) = tag[search..].find("filename") else {
                return Err(DescriptionError::Malformed(start));
            };
            let (name_start, name_end) = (search + k, search + k + "filename".len());
            search = name_end;
            // The attribute, not a part of another's name (the tag starts with the space
            // after `<mesh`).
            if !tag[..name_start].ends_with(char::is_whitespace) {
                continue;
            }
            let rest = tag[name_end..].trim_start();
            let Some(rest) = rest.strip_prefix('=') else {
                continue;
            };
            let rest = rest.trim_start();
            let Some(quote) = rest.chars().next().filter(|c| *c == '"' || *c == '\'') else {
                return Err(DescriptionError::Malformed(start));
            };
            let value_start = from + (tag.len() - rest.len()) + 1;
            let value_len = urdf[value_start..end]
                .find(quote)
                .ok_or(DescriptionError::Malformed(start))?;
            break (value_start, value_start + value_len);
        };
        spans.push(span);
        from = end;
    }
    Ok(spans)
}

fn unescape_xml(s: &str) -> String {
    s.replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// Every mesh filename of `urdf` as written (XML entities decoded).
pub fn mesh_uris(urdf: &str) -> Result<Vec<String>, DescriptionError> {
    Ok(mesh_filename_spans(urdf)?
        .into_iter()
        .map(|(a, b)| unescape_xml(&urdf[a..b]))
        .collect())
}

/// The file a mesh filename names: `package://P/rest` under P's directory in `packages`, a
/// `file://` URI as it says, a path as is or relative to `base` (the URDF's directory).
pub fn resolve_mesh(
    uri: &str,
    base: &Path,
    packages: &[(&str, &Path)],
) -> Result<PathBuf, DescriptionError> {
    let path = if let Some(rest) = uri.strip_prefix("package://") {
        let (package, rel) = rest.split_once('/').unwrap_or((rest, ""));
        let root = packages
            .iter()
            .find(|(p, _)| *p == package)
            .map(|(_, r)| *r)
            .ok_or_else(|| DescriptionError::UnknownPackage {
                uri: uri.into(),
                package: package.into(),
                known: packages
                    .iter()
                    .map(|(p, _)| *p)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        root.join(rel)
    } else if let Some(rest) = uri.strip_prefix("file://") {
        PathBuf::from(percent_decode(rest))
    } else if uri.contains("://") {
        return Err(DescriptionError::Scheme(uri.into()));
    } else {
        base.join(uri)
    };
    // Absolute, with every link followed: the URI must name the same file for a process that
    // runs elsewhere in the file system.
    match std::fs::canonicalize(&path) {
        Ok(p) if p.is_file() => Ok(p),
        _ => Err(DescriptionError::Missing {
            uri: uri.into(),
            path,
        }),
    }
}

/// `file://` and the absolute path, percent-encoded where a URI needs it (RFC 8089).
pub fn file_uri(path: &Path) -> String {
    let mut s = String::from("file://");
    for b in path.to_string_lossy().bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (
            b[i],
            b.get(i + 1).and_then(|c| hex(*c)),
            b.get(i + 2).and_then(|c| hex(*c)),
        ) {
            (b'%', Some(h), Some(l)) => {
                out.push((h * 16 + l) as u8);
                i += 3;
            }
            (c, _, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// `urdf` with every `<mesh filename>` rewritten to the `file://` URI of the file it resolves to
/// ([`resolve_mesh`]); the rest of the text is left as it was. Fails on the first mesh that is
/// not a file here.
pub fn with_file_uris(
    urdf: &str,
    base: &Path,
    packages: &[(&str, &Path)],
) -> Result<String, DescriptionError> {
    let mut out = String::with_capacity(urdf.len() + 1024);
    let mut last = 0;
    for (a, b) in mesh_filename_spans(urdf)? {
        let path = resolve_mesh(&unescape_xml(&urdf[a..b]), base, packages)?;
        out.push_str(&urdf[last..a]);
        // Percent-encoded, so the URI needs no XML escaping either.
        out.push_str(&file_uri(&path));
        last = b;
    }
    out.push_str(&urdf[last..]);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn package_and_relative_meshes_become_file_uris_and_the_rest_stays() {
        let dir =
            std::env::temp_dir().join(format!("panda_sim-description-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("pkg/meshes")).unwrap();
        std::fs::create_dir_all(dir.join("urdf")).unwrap();
        std::fs::write(dir.join("pkg/meshes/a b.stl"), b"solid").unwrap();
        std::fs::write(dir.join("urdf/c.dae"), b"<COLLADA/>").unwrap();
        let urdf = r#"<robot name="r"><link name="l">
          <visual><geometry><mesh filename="package://p/meshes/a b.stl" scale="1 1 1"/></geometry></visual>
          <collision><geometry><mesh scale="1 1 1" filename = 'c.dae'/></geometry></collision>
        </link></robot>"#;
        let pkg = dir.join("pkg");
        let out = with_file_uris(urdf, &dir.join("urdf"), &[("p", &pkg)]).unwrap();
        let canon = std::fs::canonicalize(&dir).unwrap();
        let uris = mesh_uris(&out).unwrap();
        assert_eq!(
            uris,
            [
                file_uri(&canon.join("pkg/meshes/a b.stl")),
                file_uri(&canon.join("urdf/c.dae"))
            ]
        );
        assert!(uris[0].ends_with("/pkg/meshes/a%20b.stl"), "{}", uris[0]);
        assert_eq!(
            resolve_mesh(&uris[0], Path::new("/"), &[]).unwrap(),
            canon.join("pkg/meshes/a b.stl")
        );
        assert_eq!(
            out.replace(&uris[0], "X").replace(&uris[1], "X"),
            urdf.replace("package://p/meshes/a b.stl", "X")
                .replace("c.dae", "X")
        );

        let missing = urdf.replace("a b.stl", "nothing.stl");
        assert!(matches!(
            with_file_uris(&missing, &dir.join("urdf"), &[("p", &pkg)]),
            Err(DescriptionError::Missing { .. })
        ));
        assert!(matches!(
            with_file_uris(urdf, &dir.join("urdf"), &[]),
            Err(DescriptionError::UnknownPackage { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
