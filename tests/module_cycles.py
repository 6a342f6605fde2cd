#!/usr/bin/env python3
"""Import circles between a crate's top-level modules.

For every crate of the workspace (each `Cargo.toml` under msgs/ and nodes/), a module's edges are
the `crate::m` and (from a top-level file) `super::m` paths its code names, comments and its
`#[cfg(test)] mod tests` left out; a module folder (`m/mod.rs`, `m/*.rs`) counts as the one module
`m`. Any strongly connected set of two or more modules is a circle: printed, and the exit status
is 1. `--edges` prints each crate's graph as well.
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def strip(text):
    text = re.sub(r"#\[cfg\(test\)\]\s*mod tests\s*\{.*", "", text, flags=re.S)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'"(\\.|[^"\\])*"', '""', text)
    return "\n".join(line.split("//")[0] for line in text.splitlines())


def top_module(src, path):
    rel = path.relative_to(src).with_suffix("")
    parts = rel.parts
    if parts in (("lib",), ("main",)) or parts[0] == "bin":
        return None
    return parts[0]


def crate_graph(src):
    mods = {}
    for path in sorted(src.rglob("*.rs")):
        m = top_module(src, path)
        if m is not None:
            mods.setdefault(m, []).append(path)
    edges = {m: set() for m in mods}
    for m, paths in mods.items():
        for path in paths:
            code = strip(path.read_text())
            refs = re.findall(r"\bcrate::(\w+)", code)
            # super:: from a top-level file is the crate root.
            if path.parent == src:
                refs += re.findall(r"\bsuper::(\w+)", code)
            # use crate::{a::X, b::Y}
            for group in re.findall(r"\bcrate::\{([^}]*)\}", code):
                refs += re.findall(r"(?:^|,)\s*(\w+)", group)
            for r in refs:
                if r in mods and r != m:
                    edges[m].add(r)
    return edges


def circles(edges):
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                out.append(sorted(scc))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def main():
    show = "--edges" in sys.argv
    found = 0
    crates = sorted(p.parent for p in list(ROOT.glob("nodes/*/Cargo.toml")) + [ROOT / "msgs/Cargo.toml"])
    for crate in crates:
        src = crate / "src"
        if not src.is_dir():
            continue
        edges = crate_graph(src)
        name = crate.relative_to(ROOT)
        if show:
            for m in sorted(edges):
                print(f"{name}: {m} -> {', '.join(sorted(edges[m])) or '-'}")
        for c in circles(edges):
            found += 1
            print(f"{name}: import circle among {', '.join(c)}")
    print(f"{len(crates)} crates, {found} import circle(s)")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
