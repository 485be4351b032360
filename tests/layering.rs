//! The architecture test: every `crate::…` path in `src/` points from a folder to itself or to
//! a folder below it, in the one order of the layers. A backward import fails with its file and
//! line.

use std::path::{Path, PathBuf};

/// The layers, lowest first; a folder may use its own layer and those before it.
const LAYERS: [&str; 8] = [
    "core", "geometry", "model", "semantic", "rig", "io", "fit", "plugin",
];

/// One path from a lower layer to a higher one.
#[derive(Debug, PartialEq)]
struct Violation {
    file: PathBuf,
    line: usize,
    from: String,
    to: String,
}

fn rank(layer: &str) -> Option<usize> {
    LAYERS.iter().position(|l| *l == layer)
}

/// The layers named by `crate::` paths in `source`, with their line numbers (1-based); comments
/// are skipped, `crate::{a::…, b::…}` groups give each top-level name.
fn crate_paths(source: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    // (line, text) without line comments
    let code: Vec<(usize, &str)> = source
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split("//").next().unwrap_or("")))
        .collect();
    let text: String = code.iter().map(|(_, l)| format!("{l}\n")).collect();
    let line_of = |offset: usize| text[..offset].matches('\n').count() + 1;
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    for (start, _) in text.match_indices("crate::") {
        let preceded = text[..start]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':');
        if preceded {
            continue; // `bevy_pca_body::crate_…` or `foo_crate::`
        }
        let rest = &text[start + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let (mut depth, mut segment_start) = (0usize, true);
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => segment_start = true,
                    c if segment_start && (c.is_alphanumeric() || c == '_') => {
                        let name = ident(&group[i..]);
                        let offset = start + "crate::{".len() + i;
                        found.push((line_of(offset), name));
                        segment_start = false;
                    }
                    _ => {}
                }
            }
        } else {
            found.push((line_of(start), ident(rest)));
        }
    }
    found
}

/// Every backward path in the `.rs` files under `src`.
fn violations(src: &Path) -> Vec<Violation> {
    let mut out = Vec::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let relative = path.strip_prefix(src).unwrap();
            let folder = relative.components().next().unwrap();
            let from = folder.as_os_str().to_string_lossy().to_string();
            let Some(from_rank) = rank(&from) else {
                continue; // lib.rs (the crate root and prelude) and bin/ see every layer
            };
            let source = std::fs::read_to_string(&path).unwrap();
            for (line, to) in crate_paths(&source) {
                match rank(&to) {
                    Some(to_rank) if to_rank > from_rank => out.push(Violation {
                        file: relative.to_path_buf(),
                        line,
                        from: from.clone(),
                        to,
                    }),
                    Some(_) => {}
                    None => panic!(
                        "{}:{line}: `crate::{to}` is not a layer ({LAYERS:?}); add it to the test",
                        relative.display()
                    ),
                }
            }
        }
    }
    out.sort_by(|a, b| (&a.file, a.line).cmp(&(&b.file, b.line)));
    out
}

#[test]
fn imports_point_down_the_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let found = violations(&src);
    let report: Vec<String> = found
        .iter()
        .map(|v| {
            format!(
                "src/{}:{}: {} imports {} (a higher layer)",
                v.file.display(),
                v.line,
                v.from,
                v.to
            )
        })
        .collect();
    assert!(
        report.is_empty(),
        "layer order {LAYERS:?} broken:\n{}",
        report.join("\n")
    );
}

#[test]
fn every_layer_is_a_folder_of_src() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for layer in LAYERS {
        assert!(
            src.join(layer).join("mod.rs").is_file(),
            "src/{layer}/mod.rs"
        );
    }
}

#[test]
fn a_backward_import_is_found_with_its_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    for layer in ["core", "model", "io"] {
        std::fs::create_dir(src.join(layer)).unwrap();
    }
    std::fs::write(src.join("io/mod.rs"), "use crate::model::BodyModel;\n").unwrap();
    std::fs::write(
        src.join("model/mod.rs"),
        "//! Docs.\n// use crate::io::comment_is_ignored;\nuse crate::{\n    core::MeshTopology,\n    io::read_model,\n};\n",
    )
    .unwrap();
    std::fs::write(
        src.join("core/mod.rs"),
        "fn f() { let _ = crate::model::BodyModel::mean; }\n",
    )
    .unwrap();
    assert_eq!(
        violations(src),
        vec![
            Violation {
                file: "core/mod.rs".into(),
                line: 1,
                from: "core".into(),
                to: "model".into(),
            },
            Violation {
                file: "model/mod.rs".into(),
                line: 5,
                from: "model".into(),
                to: "io".into(),
            },
        ]
    );
}
