//! The house rules of the source tree (issue 20): no function over 120
//! lines and no file over 800 under `crates/*/src` (test files aside), and
//! dependencies one way: `cloud` knows nothing of `io`.

use std::path::{Path, PathBuf};

const MAX_FUNCTION_LINES: usize = 120;
const MAX_FILE_LINES: usize = 800;

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs")
            && p.file_name().is_some_and(|n| n != "tests.rs")
        {
            out.push(p);
        }
    }
}

/// Blanks out string and char literals and `//` comments, so that braces
/// inside them do not count.
fn code_of(line: &str) -> String {
    let mut out = String::new();
    let mut chars = line.chars().peekable();
    let mut in_str = false;
    while let Some(c) = chars.next() {
        match (in_str, c) {
            (true, '\\') => {
                chars.next();
            }
            (true, '"') => in_str = false,
            (true, _) => {}
            (false, '"') => in_str = true,
            (false, '\'') => {
                // A char literal ('{', '\n') or a lifetime ('a): skip a literal only.
                let rest: String = chars.clone().take(3).collect();
                if rest.starts_with('\\') {
                    chars.nth(2);
                } else if rest.chars().nth(1) == Some('\'') {
                    chars.nth(1);
                }
            }
            (false, '/') if chars.peek() == Some(&'/') => break,
            (false, _) => out.push(c),
        }
    }
    out
}

fn is_fn_start(line: &str) -> bool {
    let t = line.trim_start();
    let t = t
        .strip_prefix("pub(crate) ")
        .or_else(|| t.strip_prefix("pub(super) "))
        .or_else(|| t.strip_prefix("pub "))
        .unwrap_or(t);
    let t = t.strip_prefix("const ").unwrap_or(t);
    let t = t.strip_prefix("unsafe ").unwrap_or(t);
    t.starts_with("fn ")
}

/// (name, first line, length) of every function longer than the limit.
fn long_functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<String> = text.lines().map(code_of).collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if !is_fn_start(line) {
            continue;
        }
        let (mut depth, mut started) = (0i64, false);
        for (j, l) in lines.iter().enumerate().skip(i) {
            if !started && l.trim_end().ends_with(';') {
                break;
            }
            for c in l.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        started = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if started && depth <= 0 {
                let len = j - i + 1;
                if len > MAX_FUNCTION_LINES {
                    let name = line.trim().split('(').next().unwrap_or("").to_string();
                    out.push((name, i + 1, len));
                }
                break;
            }
        }
    }
    out
}

#[test]
fn functions_and_files_stay_short() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    for c in ["albedo", "albedo-cli"] {
        sources(&crates.join(c).join("src"), &mut files);
    }
    assert!(files.len() > 40, "found only {} source files", files.len());
    let mut problems = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let n = text.lines().count();
        if n > MAX_FILE_LINES {
            problems.push(format!("{}: {n} lines", f.display()));
        }
        for (name, at, len) in long_functions(&text) {
            problems.push(format!("{}:{at}: {name} is {len} lines", f.display()));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_rule_finds_a_long_function() {
    let body = "    let x = '{';\n".repeat(MAX_FUNCTION_LINES);
    let text = format!("fn long() {{\n{body}}}\nfn short() {{ 1 }}\n");
    let found = long_functions(&text);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].2, MAX_FUNCTION_LINES + 2);
}

#[test]
fn cloud_knows_nothing_of_io() {
    let cloud = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/cloud.rs");
    let text = std::fs::read_to_string(cloud).unwrap();
    assert!(
        !text.contains("crate::io") && !text.contains("super::io"),
        "cloud.rs uses io"
    );
}
