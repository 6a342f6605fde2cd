#!/usr/bin/env python3
"""One error type per library crate, anyhow only in binaries.

For every crate under nodes/ with a library (`src/lib.rs`): `src/error.rs` defines
`pub enum Error` (thiserror) and `pub type Result`, re-exported at the crate root; and no library
file (everything under `src/` but `src/main.rs` and `src/bin/`) names anyhow outside comments. A
crate without a binary does not list anyhow in `[dependencies]`. Prints each fault; exit status 1
if there is one.

Two crates are exempt, for the reasons in EXEMPT.
"""
import pathlib
import re
import sys

# Code without comments, string literals or the `#[cfg(test)] mod tests` module (where anyhow may
# stand), as the import-circle check reads it.
from module_cycles import strip as code

ROOT = pathlib.Path(__file__).resolve().parent.parent
EXEMPT = {
    # The command line's crate: its library is the subcommands of the `nerfpush` and `recorder`
    # binaries (parsing and printing), so it is binary code and reports with anyhow.
    "nerfpush": "binary crate",
    # Geometry on nalgebra alone: each fallible function has its own small error type
    # (PlacementError, ActionError, ContourError), implemented on std without thiserror.
    "planar": "std-only error types per function",
}


def main():
    faults, crates = [], 0
    for lib in sorted(ROOT.glob("nodes/*/src/lib.rs")):
        src, crate = lib.parent, lib.parent.parent
        name = crate.name
        if name in EXEMPT:
            continue
        crates += 1
        error = src / "error.rs"
        if not error.exists():
            faults.append(f"{name}: no src/error.rs")
        else:
            e = code(error.read_text())
            if not re.search(r"#\[derive\([^)]*thiserror::Error[^)]*\)\]\s*pub enum Error\b", e):
                faults.append(f"{name}: src/error.rs defines no `pub enum Error` deriving thiserror::Error")
            if not re.search(r"pub type Result<", e):
                faults.append(f"{name}: src/error.rs defines no `pub type Result`")
            if not re.search(r"pub use (crate::)?error::\{[^}]*\bError\b[^}]*\bResult\b[^}]*\}", code(lib.read_text())):
                faults.append(f"{name}: lib.rs does not `pub use error::{{Error, Result}}`")
        binaries = [src / "main.rs", *src.glob("bin/*.rs")]
        for f in sorted(src.rglob("*.rs")):
            if f in binaries or (src / "bin") in f.parents:
                continue
            for i, line in enumerate(code(f.read_text()).splitlines(), 1):
                if re.search(r"\banyhow\b", line):
                    faults.append(f"{f.relative_to(ROOT)}:{i}: anyhow in library code: {line.strip()}")
        manifest = (crate / "Cargo.toml").read_text()
        deps = re.search(r"^\[dependencies\]\n(.*?)(?=^\[|\Z)", manifest, flags=re.S | re.M)
        has_bin = any(p.exists() for p in binaries)
        if deps and re.search(r"^anyhow\b", deps.group(1), flags=re.M) and not has_bin:
            faults.append(f"{name}: anyhow in [dependencies] of a crate without a binary")
    for f in faults:
        print(f)
    print(f"{crates} library crates checked ({len(EXEMPT)} exempt), {len(faults)} fault(s)")
    return 1 if faults else 0


if __name__ == "__main__":
    sys.exit(main())
